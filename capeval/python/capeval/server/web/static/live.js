// Live status: one Server-Sent Events stream per unfinished submission on the page
// (/api/submissions/ID/events); the page reloads once one is finished, so that its
// scores (rendered by the server) appear. No polling.
(function () {
  const live = Array.from(document.querySelectorAll("[data-live]"));
  if (live.length === 0 || typeof EventSource === "undefined") return;
  const finished = new Set(["scored", "failed"]);
  for (const el of live) {
    const events = new EventSource("/api/submissions/" + el.dataset.id + "/events");
    events.addEventListener("status", function (message) {
      const sub = JSON.parse(message.data);
      const badge = el.querySelector(".status");
      if (badge && badge.dataset.status !== sub.status) {
        badge.textContent = sub.status;
        badge.dataset.status = sub.status;
        badge.className = "status status-" + sub.status;
      }
      if (finished.has(sub.status)) {
        events.close();
        window.location.reload();
      }
    });
  }
})();
