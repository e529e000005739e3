// The organiser's campaign page: the progress line follows the annotators (polled every
// 3 s); the tables below it are as of the last page load.
(function () {
  const line = document.getElementById("progress");
  if (!line) return;
  const bar = line.querySelector("progress");
  const summary = line.querySelector(".summary");
  const number = new Intl.NumberFormat("en");
  async function poll() {
    try {
      const response = await fetch(line.dataset.url, {credentials: "same-origin"});
      if (response.ok) {
        const p = await response.json();
        bar.max = p.slots;
        bar.value = p.captions;
        const strong = document.createElement("strong");
        strong.textContent = Math.round(100 * p.fraction) + "%";
        summary.replaceChildren(strong, ": " + number.format(p.captions) + " of " +
          number.format(p.slots) + " captions, " + number.format(p.complete_images) + " of " +
          number.format(p.images) + " images complete");
      }
    } catch (error) { /* the next poll tries again */ }
    setTimeout(poll, 3000);
  }
  setTimeout(poll, 3000);
})();
