// A fabrication order from the form, its job followed to the end, then its pieces: preview,
// size, print estimate and STL/3MF downloads, and the comparison of workflows.
"use strict";
(() => {
  const { api, el, progressBar } = heritage;
  const form = document.getElementById("order-form");
  const state = document.getElementById("order-state");
  const result = document.getElementById("result");
  const scanId = form.dataset.scan;
  const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

  function number(name) {
    const value = form.elements[name].value;
    return value === "" ? undefined : Number(value);
  }

  function order() {
    const [kind, id] = form.elements.source.value.split(":");
    const parameters = {
      thickness_mm: number("thickness_mm"),
      length_mm: number("length_mm"),
      order_length_mm: number("order_length_mm"),
      build_volume_mm: [number("build_x"), number("build_y"), number("build_z")],
      mould_parts: Number(form.elements.mould_parts.value),
      mould_box: form.elements.mould_box.checked,
    };
    if (form.elements.scan_units.value) parameters.scan_units = form.elements.scan_units.value;
    for (const k of Object.keys(parameters)) if (parameters[k] === undefined) delete parameters[k];
    return {
      source: kind === "scan" ? { scan_id: id } : { segmentation_id: id },
      product: form.elements.product.value,
      parameters,
    };
  }

  function facts(object) {
    const list = el("dl", { class: "record" });
    for (const [key, value] of Object.entries(object)) {
      if (value === null || typeof value === "object") continue;
      list.append(el("dt", {}, key.replaceAll("_", " ")), el("dd", {}, typeof value === "number" ? +value.toFixed(3) : value));
    }
    return list;
  }

  // The two workflows of the paper's §5.3 side by side: a row per measure, "–" where a
  // workflow has no such cost (direct printing pours no silicone).
  const WORKFLOW_ROWS = [
    ["Pieces printed", "pieces", "printed_pieces"],
    ["Print time (h)", "print_hours", "print_hours"],
    ["Printer material (g)", "printed_material_g", "printed_material_g"],
    ["Silicone (g)", null, "silicone_g"],
    ["Plaster casts", null, "casts"],
    ["Plaster (g)", null, "plaster_g"],
  ];

  function workflowTable(w) {
    const cell = (part, key) => {
      const value = key && part ? part[key] : undefined;
      return el("td", {}, value === undefined ? "–" : String(typeof value === "number" ? +value.toFixed(2) : value));
    };
    const rows = WORKFLOW_ROWS.map(([label, direct, moulds]) =>
      el("tr", {}, el("th", { scope: "row" }, label), cell(w.direct, direct), cell(w.moulds, moulds)));
    rows.push(el("tr", {}, el("th", { scope: "row" }, "How"), cell(w.direct, "note"), cell(w.moulds, "note")));
    return el("table", { class: "workflows" },
      el("caption", {}, `To replace ${+Number(w.order_length_mm).toFixed(1)} mm of moulding: ${w.motifs} repeats of the motif`),
      el("thead", {}, el("tr", {}, el("th", { scope: "col" }, "Measure"), el("th", { scope: "col" }, "Printed directly"), el("th", { scope: "col" }, "Cast in moulds"))),
      el("tbody", {}, rows));
  }

  function show(job) {
    const summary = job.result || {};
    const pieces = summary.pieces || [];
    const cards = el("ul", { class: "cards" }, pieces.map((p) => el("li", { class: "card" },
      el("img", { src: p.files.png, alt: `Preview of ${p.name}`, width: 256, height: 256 }),
      el("span", { class: "title" }, `${p.name} (${p.role})`),
      el("span", { class: "meta" }, `${p.size_mm.map((v) => v.toFixed(1)).join(" × ")} mm · ${(p.volume_mm3 / 1000).toFixed(1)} cm³`
        + (p.estimate && p.estimate.hours !== undefined ? ` · ${p.estimate.hours.toFixed(1)} h` : "")),
      el("span", { class: "downloads" }, el("a", { href: p.files.stl, download: `${p.name}.stl` }, "STL"), " · ",
        el("a", { href: p.files["3mf"], download: `${p.name}.3mf` }, "3MF")))));
    const blocks = [el("p", {}, job.message || ""), facts(summary), cards];
    if (summary.workflows) blocks.push(el("h3", {}, "Direct printing or casting in moulds"), workflowTable(summary.workflows));
    for (const [key, value] of Object.entries(summary)) {
      if (key !== "workflows" && value && typeof value === "object" && !Array.isArray(value)) {
        blocks.push(el("h3", {}, key.replaceAll("_", " ")), facts(value));
      }
    }
    blocks.push(el("p", {}, el("a", { href: `/jobs/${job.id}/files/order.3mf`, download: "order.3mf" }, "All printed pieces (order.3mf)")));
    result.replaceChildren(...blocks);
    result.dataset.job = job.id;
  }

  async function follow(job, what) {
    for (;;) {
      const current = await api(`/jobs/${job.id}`);
      state.replaceChildren(`${what}: ${current.status} `, progressBar(current.progress, `${what} progress`), ` ${current.message || ""}`);
      if (current.status === "succeeded") return current;
      if (current.status === "failed" || current.status === "cancelled") {
        throw new Error((current.error && current.error.detail) || current.status);
      }
      await sleep(1000);
    }
  }

  form.addEventListener("submit", async (event) => {
    event.preventDefault();
    const button = document.getElementById("order");
    button.disabled = true;
    try {
      const job = await api("/fabrication-jobs", { method: "POST", body: order() });
      show(await follow(job, "order"));
      state.textContent = "Done.";
    } catch (error) {
      state.replaceChildren(el("span", { class: "problem" }, `The order was refused: ${error.message}`));
    } finally {
      button.disabled = false;
    }
  });

  const cut = document.getElementById("cut-motif");
  if (cut) {
    cut.addEventListener("click", async () => {
      cut.disabled = true;
      try {
        const job = await api(`/scans/${scanId}/segmentations`, { method: "POST", body: {} });
        const done = await follow(job, "segmentation");
        if (done.result && done.result.found === false) throw new Error(done.result.reason || "no repeating motif found");
        location.reload();  // the motif joins the sources
      } catch (error) {
        state.replaceChildren(el("span", { class: "problem" }, `No motif: ${error.message}`));
        cut.disabled = false;
      }
    });
  }
})();
