// Live status: poll the API for submissions that are not finished yet; reload the page
// once one is, so its scores (rendered by the server) appear.
(function () {
  const live = Array.from(document.querySelectorAll("[data-live]"));
  if (live.length === 0) return;
  const finished = new Set(["scored", "failed"]);
  async function poll() {
    let changed = false;
    for (const el of live) {
      if (!el.hasAttribute("data-live")) continue;
      const response = await fetch("/api/submissions/" + el.dataset.id, {credentials: "same-origin"});
      if (!response.ok) continue;
      const sub = await response.json();
      const badge = el.querySelector(".status");
      if (badge && badge.dataset.status !== sub.status) {
        badge.textContent = sub.status;
        badge.dataset.status = sub.status;
        badge.className = "status status-" + sub.status;
      }
      if (finished.has(sub.status)) { el.removeAttribute("data-live"); changed = true; }
    }
    if (changed) { window.location.reload(); return; }
    setTimeout(poll, 1000);
  }
  setTimeout(poll, 1000);
})();
