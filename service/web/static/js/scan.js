// A scan's page: its similar scans, its jobs with live progress, and the analyse button.
"use strict";
(() => {
  const { api, el, progressBar } = heritage;
  const similarBox = document.getElementById("similar");
  const jobsBox = document.getElementById("jobs");
  const scanId = jobsBox.dataset.scan;

  async function showSimilar() {
    if (similarBox.dataset.analysed !== "yes") return;
    try {
      const page = await api(`/scans/${scanId}/similar?k=8`);
      similarBox.replaceChildren();
      if (!page.items.length) {
        similarBox.append(el("p", { class: "muted" }, "No other analysed scan to compare with yet."));
        return;
      }
      const list = el("ul", { class: "cards" });
      for (const item of page.items) {
        list.append(el("li", { class: "card" },
          el("a", { href: `/view/scans/${item.scan_id}` },
            el("img", { src: `/scans/${item.scan_id}/views/best.png`, width: 192, height: 192,
                        alt: `Best view of the similar scan ${item.scan_id.slice(0, 8)}`, loading: "lazy" }),
            el("span", { class: "title" }, `#${item.rank} scan ${item.scan_id.slice(0, 8)}`)),
          el("span", { class: "meta" }, `distance ${item.distance.toFixed(3)} (${page.method})`)));
      }
      similarBox.append(list);
    } catch (error) {
      similarBox.replaceChildren(el("p", { class: "problem" }, `Similar scans could not be found: ${error.message}`));
    }
  }

  let timer = null;
  async function showJobs() {
    try {
      const page = await api(`/jobs?scan_id=${encodeURIComponent(scanId)}&limit=20`);
      const table = el("table", {},
        el("caption", { class: "visually-hidden" }, "The jobs of this scan, newest first"),
        el("thead", {}, el("tr", {}, ["Job", "Status", "Progress", "Message", "Files"].map((h) => el("th", { scope: "col" }, h)))));
      const body = el("tbody");
      let active = false;
      for (const job of page.items) {
        active ||= job.status === "queued" || job.status === "running";
        const files = (job.files || []).map((f) =>
          el("a", { href: `/jobs/${job.id}/files/${encodeURIComponent(f.name)}`, download: f.name }, f.name));
        body.append(el("tr", { "data-status": job.status },
          el("td", {}, el("a", { href: `/jobs/${job.id}` }, job.kind)),
          el("td", {}, job.status),
          el("td", {}, progressBar(job.progress, `${job.kind} progress`)),
          el("td", {}, job.message || (job.error && job.error.detail) || ""),
          el("td", { class: "files" }, files.flatMap((a, i) => (i ? [" ", a] : [a])))));
      }
      table.append(body);
      jobsBox.replaceChildren(page.items.length ? table : el("p", { class: "muted" }, "No jobs yet."));
      clearTimeout(timer);
      if (active) timer = setTimeout(showJobs, 1500);
      else if (jobsBox.dataset.wasActive === "yes") location.reload();  // the analysis finished: show it
      jobsBox.dataset.wasActive = active ? "yes" : "no";
    } catch (error) {
      jobsBox.replaceChildren(el("p", { class: "problem" }, `Jobs could not be read: ${error.message}`));
    }
  }

  const analyse = document.getElementById("analyse");
  if (analyse) {
    analyse.addEventListener("click", async () => {
      const message = document.getElementById("action-message");
      analyse.disabled = true;
      try {
        const job = await api(`/scans/${scanId}/analyses`, { method: "POST", body: {} });
        message.textContent = `Analysis ${job.id.slice(0, 8)} is ${job.status}.`;
        showJobs();
      } catch (error) {
        message.textContent = `The analysis was refused: ${error.message}`;
      } finally {
        analyse.disabled = false;
      }
    });
  }
  showSimilar();
  showJobs();
})();
