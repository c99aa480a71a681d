// YASGUI against our own /sparql, with nothing fetched from elsewhere: no endpoint catalogue,
// no prefix.cc or LOV autocompletion (the back offices it runs in are often offline).
"use strict";
(() => {
  const examples = JSON.parse(document.getElementById("examples").textContent);
  Yasgui.Yasqe.defaults.autocompleters = ["variables"];
  const first = examples.length ? examples[0].query : "SELECT * WHERE { ?s ?p ?o } LIMIT 10";
  const yasgui = new Yasgui(document.getElementById("yasgui"), {
    requestConfig: {
      endpoint: "/sparql",
      method: "POST",
      headers: heritage.csrf ? { "X-CSRF-Token": heritage.csrf } : {},
    },
    copyEndpointOnNewTab: false,
    endpointCatalogueOptions: { getData: () => [] },
    persistenceId: null,  // a fresh editor each visit: the examples may have changed
    yasqe: { value: first },
  });
  document.querySelectorAll("[data-example]").forEach((button) => {
    button.addEventListener("click", () => {
      const tab = yasgui.getTab();
      tab.setQuery(examples[Number(button.dataset.example)].query);
      tab.getYasqe().focus();
    });
  });
  // YASGUI's own markup fails axe in five places; mended here, whenever it draws: its tab
  // bar (a tablist holding a button) is hidden, as the examples load into the one tab; its
  // endpoint box, CodeMirror's textarea and the results table's page-size menu get labels;
  // the editor's scroll area takes focus.
  function mend() {
    document.querySelectorAll("#yasgui .tabsList").forEach((bar) => {
      bar.style.display = "none";  // (its own CSS display overrides the hidden attribute)
      bar.removeAttribute("role");
      bar.querySelectorAll("[role]").forEach((tab) => tab.removeAttribute("role"));
    });
    document.querySelectorAll("#yasgui input.autocomplete").forEach((box) => box.setAttribute("aria-label", "SPARQL endpoint"));
    document.querySelectorAll("#yasgui .CodeMirror textarea").forEach((area) => area.setAttribute("aria-label", "SPARQL query"));
    document.querySelectorAll("#yasgui .CodeMirror-scroll").forEach((scroll) => scroll.setAttribute("tabindex", "0"));
    document.querySelectorAll("#yasgui select.tableSizer:not([aria-label])").forEach((menu) => menu.setAttribute("aria-label", "Results per page"));
  }
  mend();
  // the results are drawn after the response, some of them later still (the table's pager):
  // mend after every change of the markup (children only, so mending does not call itself)
  new MutationObserver(mend).observe(document.getElementById("yasgui"), { childList: true, subtree: true });
  window.heritageYasgui = yasgui;  // for the browser tests
})();
