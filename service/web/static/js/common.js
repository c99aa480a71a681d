// What every page's script shares: calls to the API with the sign-in's CSRF token, and
// building elements without ever parsing server data as HTML.
"use strict";
const heritage = (() => {
  const csrf = document.querySelector('meta[name="csrf-token"]')?.content || "";

  async function api(path, { method = "GET", body, headers = {}, accept = "application/json" } = {}) {
    const sent = { Accept: accept, ...headers };
    if (method !== "GET" && csrf) sent["X-CSRF-Token"] = csrf;
    if (body !== undefined && !(body instanceof FormData) && typeof body !== "string") {
      sent["Content-Type"] = "application/json";
      body = JSON.stringify(body);
    }
    const response = await fetch(path, { method, body, headers: sent, credentials: "same-origin" });
    const type = response.headers.get("Content-Type") || "";
    const data = type.includes("json") ? await response.json() : await response.text();
    if (!response.ok) {
      const detail = (data && data.detail) || (data && data.title) || response.statusText;
      const error = new Error(detail);
      error.status = response.status;
      error.problem = data;
      throw error;
    }
    return data;
  }

  // el("a", {href: "/x", class: "y"}, "text", child, ...): text is always text
  function el(tag, attrs = {}, ...children) {
    const node = document.createElement(tag);
    for (const [name, value] of Object.entries(attrs)) {
      if (value === null || value === undefined || value === false) continue;
      if (name === "class") node.className = value;
      else node.setAttribute(name, value === true ? "" : String(value));
    }
    for (const child of children.flat()) {
      if (child === null || child === undefined) continue;
      node.append(child instanceof Node ? child : document.createTextNode(String(child)));
    }
    return node;
  }

  function progressBar(fraction, label) {
    const value = Math.round(Math.max(0, Math.min(1, fraction || 0)) * 100);
    return el("progress", { max: 100, value, "aria-label": label }, `${value}%`);
  }

  return { api, el, progressBar, csrf };
})();
