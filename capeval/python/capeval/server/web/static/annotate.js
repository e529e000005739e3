// The annotator page: the caption rules checked as you type (the server checks them
// again, and what only it can: duplicates, leases), and nothing typed lost. The text is
// kept in this browser's storage until the server has stored it, so a reload, a closed
// tab or a failed request gives it back. The Save button is disabled until this script
// runs (before, it would submit the form natively and lose the text), and the form is
// frozen while a save is on its way (what was typed meanwhile would go unsaved).
(function () {
  const form = document.getElementById("caption-form");
  if (!form) return;
  const box = document.getElementById("caption");
  const list = document.getElementById("problems");
  const save = document.getElementById("save");
  const key = "capeval-draft:" + form.dataset.campaign + ":" + form.dataset.slot;
  const minWords = Number(form.dataset.minWords);
  const WORD = /[A-Za-z0-9]+(?:['\u2019][A-Za-z]+)?/g;
  const THERE_IS = /^\W*there\s*(?:is|are|'s|\u2019s)\b/i;

  function problems(text) {
    const found = [];
    if (!text.trim()) return ["Write a caption before saving."];
    const count = (text.match(WORD) || []).length;
    if (count < minWords) found.push("Use at least " + minWords + " words (this caption has " + count + ").");
    if (THERE_IS.test(text)) found.push('Do not start with "There is" or "There are": say what is there, e.g. "A dog lies on a sofa".');
    return found;
  }
  function show(messages) {
    list.replaceChildren(...messages.map(function (m) {
      const li = document.createElement("li");
      li.textContent = m;
      return li;
    }));
  }

  // text typed before this script ran (with no listener to keep it) is a draft too
  if (box.value !== box.defaultValue) localStorage.setItem(key, box.value);
  const draft = localStorage.getItem(key);
  if (draft !== null && draft !== box.value) {
    box.value = draft;
    document.getElementById("draft-note").hidden = false;
  }
  let touched = false;
  box.addEventListener("input", function () {
    localStorage.setItem(key, box.value);
    if (touched) show(problems(box.value));
  });
  box.addEventListener("blur", function () { touched = true; show(problems(box.value)); });

  function saving(yes) { box.readOnly = yes; save.disabled = yes; }

  form.addEventListener("submit", async function (event) {
    event.preventDefault();
    touched = true;
    const local = problems(box.value);
    if (local.length) { show(local); return; }
    localStorage.setItem(key, box.value);
    saving(true);
    let response;
    try {
      response = await fetch("/api/annotate/captions", {
        method: "POST", credentials: "same-origin",
        headers: {"content-type": "application/json", "x-csrf-token": form.dataset.csrf},
        body: JSON.stringify({slot_id: Number(form.dataset.slot), caption: box.value}),
      });
    } catch (error) {
      saving(false);
      show(["Not saved: the server could not be reached. Your text is kept in this browser; try again."]);
      return;
    }
    const body = await response.json().catch(function () { return {}; });
    if (response.ok) {
      localStorage.removeItem(key);
      window.location.assign(body.next || "/annotate");  // frozen until the next page
      return;
    }
    saving(false);
    if (body.problems) {
      show(body.problems.map(function (p) { return p.message; }));
    } else {
      show(["Not saved (" + response.status + "): " + (body.detail || "the server refused it") + ". Your text is kept in this browser."]);
    }
  });
  // back to this page from the browser's cache: it was frozen by the save that left it
  window.addEventListener("pageshow", function (event) { if (event.persisted) saving(false); });
  save.disabled = false;
})();
