// Accept or reject a guess in one click; the card says what happened and leaves the queue.
"use strict";
(() => {
  const { api } = heritage;
  document.querySelectorAll("#suggestions [data-review]").forEach((button) => {
    button.addEventListener("click", async () => {
      const card = button.closest("[data-id]");
      const state = card.querySelector(".state");
      card.querySelectorAll("button").forEach((b) => (b.disabled = true));
      try {
        const done = await api(`/assignments/${card.dataset.id}/${button.dataset.review}`, { method: "POST" });
        state.textContent = done.status === "accepted" ? "Accepted: the record now has it." : "Rejected.";
        card.dataset.status = done.status;
      } catch (error) {
        state.textContent = `Not saved: ${error.message}`;
        card.querySelectorAll("button").forEach((b) => (b.disabled = false));
      }
    });
  });
})();
