// Upload many scans at once: the bytes' progress (XHR reports it, fetch does not), then the
// ingest and the analysis read from the API until they end, and every refusal in words.
"use strict";
(() => {
  const { api, el, progressBar, csrf } = heritage;
  const form = document.getElementById("upload-form");
  const zone = document.getElementById("dropzone");
  const input = document.getElementById("files");
  const list = document.getElementById("uploads");
  const maxBytes = Number(form.dataset.maxBytes);
  const objectId = form.dataset.object;

  function row(file) {
    document.getElementById("no-uploads")?.remove();
    const state = el("span", { class: "state" }, "waiting");
    const bar = progressBar(0, `${file.name} progress`);
    const detail = el("span", { class: "detail" });
    const item = el("li", { "data-file": file.name }, el("strong", {}, file.name), " ", bar, " ", state, " ", detail);
    list.append(item);
    return {
      item,
      set(text, fraction, note = "") {
        state.textContent = text;
        if (fraction !== null) bar.replaceWith(Object.assign(bar, { value: Math.round(fraction * 100) }));
        detail.replaceChildren(...(note instanceof Node ? [note] : [note]));
        item.dataset.state = text;
      },
    };
  }

  function send(file, shown) {
    return new Promise((resolve, reject) => {
      const body = new FormData();
      body.append("file", file);
      const units = form.elements.units.value, up = form.elements.up_axis.value;
      if (units) body.append("units", units);
      if (up) body.append("up_axis", up);
      const xhr = new XMLHttpRequest();
      xhr.open("POST", "/scans");
      xhr.setRequestHeader("Accept", "application/json");
      if (csrf) xhr.setRequestHeader("X-CSRF-Token", csrf);
      xhr.upload.onprogress = (e) => e.lengthComputable && shown.set("uploading", e.loaded / e.total);
      xhr.onload = () => {
        let data = null;
        try { data = JSON.parse(xhr.responseText); } catch { /* not JSON: said below */ }
        if (xhr.status === 200 || xhr.status === 201) resolve(data);
        else reject(new Error((data && (data.detail || data.title)) || `the server answered ${xhr.status}`));
      };
      xhr.onerror = () => reject(new Error("the connection failed; nothing was stored"));
      xhr.send(body);
    });
  }

  const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

  async function follow(scan, shown) {
    let current = scan;
    while (current.status === "pending") {
      shown.set("ingesting", 1, "reading the mesh…");
      await sleep(700);
      current = await api(`/scans/${scan.id}`);
    }
    const link = el("a", { href: `/view/scans/${scan.id}` }, "open the scan");
    if (current.status !== "ready") {
      shown.set("rejected", 1, el("span", { class: "problem" }, current.reason || "the mesh was refused"));
      return;
    }
    if (objectId) await attach(scan.id);
    for (;;) {
      const analysis = await api(`/scans/${scan.id}/analysis`);
      if (analysis.status === "ready") { shown.set("ready", 1, link); return; }
      if (analysis.status === "none") { shown.set("ready", 1, el("span", {}, "ingested (no analysis queued) · ", link)); return; }
      if (analysis.status === "failed") { shown.set("analysis failed", 1, link); return; }
      const job = analysis.pending_job;
      shown.set("analysing", job ? job.progress : 0, job && job.message ? job.message : "waiting for a worker…");
      await sleep(1000);
    }
  }

  async function attach(scanId) {  // the scan joins the object's record
    const response = await fetch(`/objects/${objectId}`, { headers: { Accept: "application/json" } });
    const current = await response.json();
    const scans = [...(current.record.scans || []), { scan: scanId }];
    await api(`/objects/${objectId}`, { method: "PATCH", body: { scans },
      headers: { "If-Match": response.headers.get("ETag") || "*" } });
  }

  async function upload(file) {
    const shown = row(file);
    if (file.size > maxBytes) {
      shown.set("refused", 0, el("span", { class: "problem" }, `larger than the ${Math.round(maxBytes / 1048576)} MB limit`));
      return;
    }
    try {
      const scan = await send(file, shown);
      shown.item.dataset.scan = scan.id;
      await follow(scan, shown);
    } catch (error) {
      shown.set("refused", 0, el("span", { class: "problem" }, error.message));
    }
  }

  async function uploadAll(files) {
    for (const file of files) await upload(file);  // one at a time: the bytes share one link
  }

  input.addEventListener("change", () => { uploadAll([...input.files]); input.value = ""; });
  ["dragenter", "dragover"].forEach((t) => zone.addEventListener(t, (e) => { e.preventDefault(); zone.classList.add("over"); }));
  ["dragleave", "drop"].forEach((t) => zone.addEventListener(t, (e) => { e.preventDefault(); zone.classList.remove("over"); }));
  zone.addEventListener("drop", (e) => uploadAll([...e.dataTransfer.files]));
})();
