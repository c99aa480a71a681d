// The collection's filters apply as soon as one is ticked (the Apply button stays for
// keyboards and for browsers without scripts).
"use strict";
document.querySelectorAll('#search .facet input[type="checkbox"]').forEach((box) => {
  box.addEventListener("change", () => {
    const form = document.getElementById("search");
    form.querySelectorAll('input[name="offset"]').forEach((n) => n.remove());
    form.submit();
  });
});
