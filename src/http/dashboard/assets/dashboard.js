// quadid dashboard: sends the page's forms to the JSON API, with the bearer token typed in the
// header (kept in this browser's localStorage). Messages are set as text, never as markup.
(function () {
  "use strict";
  var KEY = "quadid-token";
  var FLASH = "quadid-flash";

  function $(selector, root) { return (root || document).querySelector(selector); }
  function all(selector, root) { return Array.prototype.slice.call((root || document).querySelectorAll(selector)); }

  function token() { var el = $("#token"); return el ? el.value.trim() : ""; }

  function say(text, ok) {
    var el = $("#status");
    if (!el) { return; }
    el.textContent = text;
    el.className = ok ? "ok" : "error";
  }

  // Shows a message after the reload that follows a change.
  function flash(text) { sessionStorage.setItem(FLASH, text); }

  async function call(method, url, body, isJson) {
    var headers = {};
    if (token()) { headers["Authorization"] = "Bearer " + token(); }
    if (isJson) { headers["Content-Type"] = "application/json"; }
    var options = { method: method, headers: headers };
    if (body !== undefined) { options.body = isJson ? JSON.stringify(body) : body; }
    var response = await fetch(url, options);
    var text = await response.text();
    var data = null;
    try { data = text ? JSON.parse(text) : null; } catch (e) { data = null; }
    if (!response.ok) {
      var err = data && data.error ? data.error : { code: response.status, message: text };
      throw new Error(err.message + " (" + err.code + ")");
    }
    return data;
  }

  function busy(form, on) { all("button", form).forEach(function (b) { b.disabled = on; }); }

  function guard(form, work) {
    form.addEventListener("submit", async function (event) {
      event.preventDefault();
      busy(form, true);
      say("working…", true);
      try { await work(form); } catch (e) { say(e.message, false); } finally { busy(form, false); }
    });
  }

  // Empty fields are left out: the API takes an absent field as "use the default".
  async function upload(form) {
    var data = new FormData();
    new FormData(form).forEach(function (value, key) {
      var empty = value instanceof File ? value.size === 0 && !value.name : String(value).trim() === "";
      if (!empty) { data.append(key, value); }
    });
    var log = await call("POST", "/api/logs", data, false);
    flash("Stored log " + log.id + ": " + log.name + " (" + log.samples + " samples)");
    location.reload();
  }

  function number(text, name) {
    var v = Number(text);
    if (!isFinite(v)) { throw new Error(name + " must be a number, got " + JSON.stringify(text)); }
    return v;
  }

  var PARSE = {
    text: function (v) { return v; },
    int: function (v, name) { return Math.round(number(v, name)); },
    list: function (v, name) { return v.split(",").map(function (x) { return number(x.trim(), name); }); },
    window: function (v, name) {
      var parts = v.split(",").map(function (x) { return number(x.trim(), name); });
      if (parts.length !== 2) { throw new Error("window must be start,end in seconds"); }
      return parts;
    },
    delay: function (v, name) { return v === "estimate" || v === "none" ? v : number(v, name); },
    json: function (v) { return JSON.parse(v); }
  };

  function fitBody(form) {
    var body = { log_id: Number(form.elements.log_id.value) };
    all("[data-type]", form).forEach(function (el) {
      var label = el.closest("label");
      var value = el.value.trim();
      if (!value || (label && label.hidden)) { return; }
      var parsed = PARSE[el.dataset.type](value, el.name);
      if (el.dataset.type === "json") { Object.assign(body, parsed); } else { body[el.name] = parsed; }
    });
    return body;
  }

  async function fit(form) {
    var kind = form.elements.kind.value;
    var result = await call("POST", "/api/fits/" + kind, fitBody(form), true);
    var first = result.models[0];
    flash("Fitted model " + first.id + ": " + first.name);
    location.href = "/models/" + first.id;
  }

  // Shows only the options the chosen fit takes.
  function showOptions(form) {
    var kind = form.elements.kind.value;
    all("label[data-kinds]", form).forEach(function (label) {
      label.hidden = label.dataset.kinds.split(" ").indexOf(kind) < 0;
    });
  }

  async function rename(form) {
    var id = form.dataset.model;
    var tags = form.elements.tags.value.split(",").map(function (t) { return t.trim(); })
      .filter(function (t) { return t.length > 0; });
    var body = { name: form.elements.name.value.trim(), notes: form.elements.notes.value, tags: tags };
    await call("PATCH", "/api/models/" + id, body, true);
    flash("Saved model " + id);
    location.reload();
  }

  async function remove(url, what, next) {
    if (!window.confirm("Delete " + what + "?")) { return; }
    try {
      await call("DELETE", url);
      flash("Deleted " + what);
      location.href = next;
    } catch (e) { say(e.message, false); }
  }

  function start() {
    var field = $("#token");
    if (field) {
      field.value = localStorage.getItem(KEY) || "";
      field.addEventListener("input", function () { localStorage.setItem(KEY, field.value.trim()); });
    }
    var message = sessionStorage.getItem(FLASH);
    if (message) { sessionStorage.removeItem(FLASH); say(message, true); }
    var up = $("#upload-form");
    if (up) { guard(up, upload); }
    var fitForm = $("#fit-form");
    if (fitForm) {
      showOptions(fitForm);
      fitForm.elements.kind.addEventListener("change", function () { showOptions(fitForm); });
      guard(fitForm, fit);
    }
    var renameForm = $("#rename-form");
    if (renameForm) { guard(renameForm, rename); }
    var del = $("#delete-model");
    if (del) {
      del.addEventListener("click", function () { remove("/api/models/" + del.dataset.model, "model " + del.dataset.model, "/"); });
    }
    all("[data-delete-log]").forEach(function (button) {
      var id = button.dataset.deleteLog;
      button.addEventListener("click", function () { remove("/api/logs/" + id, "log " + id, "/"); });
    });
    document.body.dataset.ready = "true";
  }

  if (document.readyState === "loading") { document.addEventListener("DOMContentLoaded", start); } else { start(); }
})();
