// The page: choose a photo, send it with the options (the server's one option table, GET /api/options),
// follow the job's stages (server-sent events, polling if they fail), then show the relief in the
// viewer, what the mesh is, the stage pictures and the downloads.

const $ = (id) => document.getElementById(id);
const STAGE_NAMES = {
  face: "Finding the face and its landmarks",
  subject: "Finding the subject: head, hair, shoulders",
  align: "Placing it in the working frame",
  npr: "Abstracting lines and tones",
  relight: "Relighting under fixed lights",
  mapping: "Making the relief images",
  shape: "Recovering the shape",
  outputs: "Writing the mesh, height maps and pictures",
};
const form = $("form"), input = $("photo"), drop = $("drop"), go = $("go");
let sent = null; // what the last job was asked (a failed job's JSON has no options)
let file = null, source = null, pollTimer = null, clock = null, started = 0, current = null;
let frameFit = null; // where the chosen photo lies in the working frame, once a job has found its subject
let madeFrom = null; // the photo the shown job was made from
let limitBytes = 25 * 1024 * 1024, table = null, sizeDefaults = { rectangle: 60, ellipse: 60, coin: 38.6 };

const EMPTY_TEXT = $("viewer-empty").querySelector("p").textContent;
let viewer = null; // the 3D view, once three.js has loaded (see viewerReady, after the form)

// ---- the form, from the server's table

function radios(box, entries, checked, helpBox) {
  box.innerHTML = "";
  for (const e of entries) {
    const label = document.createElement("label");
    label.title = e.paper ? `${e.help}. In the paper's terms: ${e.paper}` : e.help;
    const radio = document.createElement("input");
    radio.type = "radio";
    radio.name = box.dataset.name;
    radio.value = e.name;
    radio.checked = e.name === checked;
    const text = document.createElement("span");
    text.textContent = e.label;
    label.append(radio, text);
    box.append(label);
  }
  if (helpBox) {
    const show = () => {
      const e = entries.find((x) => x.name === box.querySelector("input:checked").value);
      helpBox.textContent = e.help.charAt(0).toUpperCase() + e.help.slice(1) + ".";
      if (e.paper) {
        const small = document.createElement("span");
        small.className = "paper";
        small.textContent = ` In the paper: ${e.paper}.`;
        helpBox.append(small);
      }
    };
    box.addEventListener("change", show);
    show();
  }
}

const option = (name) => table.options.find((o) => o.name === name);
const checked = (name) => form.querySelector(`input[name=${name}]:checked`).value;

const optionsReady = fetch("/api/options").then((r) => r.json()).then((t) => {
  table = t;
  sizeDefaults = t.size_defaults;
  radios($("methods"), t.methods, option("method").default, $("method-help"));
  radios($("outlines"), t.outlines, option("shape").default);
  radios($("regions"), t.regions, option("region").default, $("region-help"));
  // Each number field takes its range and default from the table, so the page and the API agree.
  for (const el of form.querySelectorAll("input[type=number][data-name]")) {
    const o = option(el.dataset.name);
    if (!o) continue;
    if (o.low !== null) el.min = o.low_closed ? o.low : o.type === "int" ? o.low + 1 : o.low;
    if (o.high !== null) el.max = o.high;
    if (o.default !== null && o.default !== "") { el.value = o.default; el.placeholder = String(o.default); }
    el.title = o.help;
  }
  $("size-mm").value = sizeDefaults[checked("shape")];
  updateMeshFields();
});

// three.js is a megabyte of modules and a WebGL start-up (seconds in a software renderer): the form and
// its choices never wait for it. Its modules are fetched from the start, beside the table (the network is
// idle while the form is filled), but the WebGL start-up, which holds the page's thread, comes after the
// choices are on the page; a viewer that cannot load leaves the form, the job and the downloads working.
const viewerModule = import("/static/viewer.js");
viewerModule.catch(() => {}); // its failure is said once the form is there, below
const viewerReady = optionsReady.catch(() => {}).then(() => viewerModule).then(({ createViewer, MAX_ELEVATION }) => {
  $("light-el").max = MAX_ELEVATION;
  viewer = createViewer($("view"));
  window.basreliefViewer = viewer; // for the browser test and the curious
  viewer.onlight = (az, el) => { $("light-az").value = Math.round(az); $("light-el").value = Math.round(el); showLight(az, el); };
  viewer.setMaterial(document.querySelector(".swatch.active").dataset.material);
  lightFromSliders();
  return viewer;
}).catch((e) => {
  $("viewer-empty").querySelector("p").textContent = "This browser cannot show the 3D view (" + e.message + "). The downloads and pictures still work.";
  return null;
});

fetch("/api/health").then((r) => r.json()).then((h) => {
  limitBytes = h.max_upload_bytes;
  $("limit-mb").textContent = String(Math.round(h.max_upload_bytes / 2 ** 20));
  const hours = h.ttl_s / 3600;
  $("ttl").textContent = hours >= 1.5 ? `${Math.round(hours)} hours` : hours >= 1 ? "an hour" : `${Math.round(h.ttl_s / 60)} minutes`;
}).catch(() => {});

function say(text, kind) {
  const m = $("message");
  m.textContent = text;
  m.className = "message" + (kind ? " " + kind : "");
  m.hidden = !text;
}

function setButton() {
  go.disabled = !file || document.body.dataset.job === "running";
  if (document.body.dataset.job === "running") go.textContent = "Working…";
  else if (!file) go.textContent = "Choose a photo first";
  else go.textContent = current ? "Make it again with these settings" : "Make relief";
}

// ---- the photo

// The first bytes of the picture formats the server reads that a browser may not decode (TIFF, PNM).
const SIGNATURES = [[0xff, 0xd8, 0xff], [0x89, 0x50, 0x4e, 0x47], [0x49, 0x49, 0x2a, 0x00], [0x4d, 0x4d, 0x00, 0x2a],
  [0x47, 0x49, 0x46, 0x38], [0x42, 0x4d]];
const PNM = /^P[1-7]\s/;

// Whether the file is a picture, told before anything is sent: its first bytes, else the browser's decoder.
async function isPicture(f) {
  const head = new Uint8Array(await f.slice(0, 16).arrayBuffer());
  if (SIGNATURES.some((sig) => sig.every((b, i) => head[i] === b))) return true;
  const text = String.fromCharCode(...head);
  if ((text.startsWith("RIFF") && text.slice(8, 12) === "WEBP") || PNM.test(text)) return true;
  try { (await createImageBitmap(f)).close(); return true; } catch (e) { return false; }
}

// Why this file cannot be sent, in one sentence; "" when it can.
async function refusal(f) {
  if (f.size > limitBytes) return `${f.name} is ${(f.size / 2 ** 20).toFixed(1)} MB; the limit is ${(limitBytes / 2 ** 20).toFixed(0)} MB. Choose a smaller photo.`;
  if (!(await isPicture(f))) return `${f.name} is not a picture (JPEG, PNG, TIFF or WebP). Choose a photo.`;
  return "";
}

// No photo chosen: the old one is forgotten too, so the button cannot make it again.
function clearPhoto() {
  file = null;
  input.value = "";
  frameFit = null;
  const thumb = $("thumb");
  if (thumb.src) URL.revokeObjectURL(thumb.src);
  thumb.removeAttribute("src");
  thumb.hidden = true;
  $("drop-empty").hidden = false;
  $("file-name").hidden = true;
  drop.classList.remove("has-photo");
  drawFraming();
  setButton();
}

let choices = 0; // a slow check of an earlier file must not undo a later choice
async function choose(f) {
  if (!f) return;
  const mine = ++choices;
  const why = await refusal(f);
  if (mine !== choices) return;
  if (why) { clearPhoto(); say(why); return; }
  say("");
  showPhoto(f);
  current = null;
  setButton();
}

// The photo in the drop box and in the framing preview.
function showPhoto(f) {
  file = f;
  frameFit = null;
  const thumb = $("thumb");
  if (thumb.src) URL.revokeObjectURL(thumb.src);
  thumb.onerror = () => { // not a picture the browser shows (a TIFF): name it only
    thumb.hidden = true;
    drop.classList.remove("has-photo");
    $("drop-empty").hidden = false;
    drawFraming();
  };
  thumb.onload = drawFraming;
  thumb.src = URL.createObjectURL(f);
  thumb.hidden = false;
  $("drop-empty").hidden = true;
  $("file-name").textContent = f.name;
  $("file-name").hidden = false;
  drop.classList.add("has-photo");
}
input.addEventListener("change", () => choose(input.files[0]));
for (const ev of ["dragenter", "dragover"])
  drop.addEventListener(ev, (e) => { e.preventDefault(); drop.classList.add("over"); });
for (const ev of ["dragleave", "drop"])
  drop.addEventListener(ev, (e) => { e.preventDefault(); drop.classList.remove("over"); });
drop.addEventListener("drop", (e) => choose(e.dataTransfer.files[0]));

// ---- options

function updateMeshFields() {
  if (!table) return;
  const shape = checked("shape");
  $("size-label").textContent = shape === "coin" ? "Diameter" : "Width";
  // a coin's rim, or a plaque's raised frame (none unless a width is given)
  $("rim-label").firstChild.textContent = shape === "coin" ? "Rim " : "Frame ";
  $("rim-mm").placeholder = shape === "coin" ? "1.5" : "none";
  $("design").classList.toggle("off", shape !== "coin");
  for (const el of $("design").querySelectorAll("input, select")) el.disabled = shape !== "coin";
  const size = parseFloat($("size-mm").value), ratio = parseFloat($("ratio").value);
  if (size > 0 && ratio > 0) $("depth-mm").placeholder = (size / ratio).toFixed(2);
  drawFraming();
}
form.addEventListener("input", updateMeshFields);
form.addEventListener("change", (e) => {
  if (e.target.name === "shape") { // a size still at one outline's default follows to the next's
    const size = parseFloat($("size-mm").value);
    if (Object.values(sizeDefaults).includes(size)) $("size-mm").value = sizeDefaults[e.target.value];
  }
  updateMeshFields();
});

// Framing: zoom and move the subject; the crop box is what of the working frame the object holds.
function cropBox() {
  const zoom = +$("zoom").value / 100, dx = +$("dx").value / 100, dy = +$("dy").value / 100;
  const side = 1 / zoom;
  return [(1 - side) / 2 - dx * side, (1 - side) / 2 + dy * side, side, side];
}
function drawFraming() {
  const [x, y, w, h] = cropBox();
  $("zoom-out").textContent = $("zoom").value + "%";
  $("dx-out").textContent = (+$("dx").value > 0 ? "+" : "") + $("dx").value;
  $("dy-out").textContent = (+$("dy").value > 0 ? "+" : "") + $("dy").value;
  // The outline is 100 x 120 (the working frame's aspect); the subject is drawn where the crop puts it.
  const shape = table ? checked("shape") : "rectangle";
  const outline = $("frame-outline"), clip = $("frame-clip-shape");
  const attrs = shape === "rectangle" ? { x: -50, y: -60, width: 100, height: 120, rx: 2, ry: 2 }
    : shape === "ellipse" ? { x: -50, y: -60, width: 100, height: 120, rx: 50, ry: 60 }
      : { x: -50, y: -50, width: 100, height: 100, rx: 50, ry: 50 };
  for (const el of [outline, clip]) for (const [k, v] of Object.entries(attrs)) el.setAttribute(k, v);
  const s = 1 / w, tx = -(x + w / 2 - 0.5) * 100 * s, ty = -(y + h / 2 - 0.5) * 120 * s;
  $("frame-subject").setAttribute("transform", `translate(${tx} ${ty}) scale(${s})`);
  drawFramePhoto();
}

// The chosen photo in the preview's frame (100 x 120 units, centred on 0): where the last job put it
// (the server's photo-to-frame affine), or, before the subject is found, centred and filling the frame.
function drawFramePhoto() {
  const img = $("frame-photo"), thumb = $("thumb");
  const shown = file && !thumb.hidden && thumb.naturalWidth > 0;
  img.style.display = shown ? "" : "none";
  $("frame-silhouette").style.display = shown ? "none" : "";
  if (!shown) return;
  const w = thumb.naturalWidth, h = thumb.naturalHeight;
  img.setAttribute("href", thumb.src);
  img.setAttribute("width", w);
  img.setAttribute("height", h);
  let m;
  if (frameFit) {
    const [[a, b, c], [d, e, f]] = frameFit.affine, sx = 100 / frameFit.width, sy = 120 / frameFit.height;
    m = [a * sx, d * sy, b * sx, e * sy, c * sx - 50, f * sy - 60];
  } else {
    const k = Math.max(100 / w, 120 / h);
    m = [k, 0, 0, k, (-w * k) / 2, (-h * k) / 2];
  }
  img.setAttribute("transform", `matrix(${m.map((v) => +v.toFixed(6)).join(" ")})`);
  $("frame-preview").dataset.placed = frameFit ? "job" : "centred";
}
for (const id of ["zoom", "dx", "dy"]) $(id).addEventListener("input", drawFraming);
$("frame-reset").addEventListener("click", () => { $("zoom").value = 100; $("dx").value = 0; $("dy").value = 0; drawFraming(); });

function fieldLabel(el) {
  const label = el.closest("label");
  const text = label && label.querySelector(".label, .sublabel");
  return text ? text.firstChild.textContent.trim() : el.dataset.name;
}

// A number out of its range is named here, before anything is sent; the server would say the same (422).
function checkNumbers() {
  for (const el of form.querySelectorAll("input[type=number][data-name]")) {
    if (el.disabled || el.value === "") continue;
    const v = Number(el.value), o = table && option(el.dataset.name);
    if (!Number.isFinite(v)) return `${fieldLabel(el)}: “${el.value}” is not a number.`;
    if (!o) continue;
    const low = o.low !== null && (o.low_closed ? v < o.low : v <= o.low);
    const high = o.high !== null && v >= o.high;
    if (o.type === "int" && !Number.isInteger(v)) return `${fieldLabel(el)} must be a whole number.`;
    if (low) { el.focus(); return `${fieldLabel(el)} must be ${o.low_closed ? "at least " + o.low : o.low === 0 ? "more than 0" : "more than " + o.low}.`; }
    if (high) { el.focus(); return `${fieldLabel(el)} must be less than ${o.high}.`; }
  }
  return "";
}

function formData() {
  const fd = new FormData();
  fd.append("photo", file, file.name);
  fd.append("method", checked("method"));
  fd.append("region", checked("region"));
  fd.append("shape", checked("shape"));
  fd.append("die", checked("die"));
  fd.append("npr", $("npr").checked ? "true" : "false");
  fd.append("require_face", $("require-face").checked ? "true" : "false");
  fd.append("frame_size", $("size").value);
  fd.append("alignment", $("alignment").value);
  fd.append("face", $("face").value);
  for (const el of form.querySelectorAll("input[type=number][data-name]")) {
    if (!el.disabled && el.value !== "") fd.append(el.dataset.name, el.value);
  }
  for (const el of form.querySelectorAll("[data-text]")) { // the glasses, the hair; the coin's legends, style, border and field
    if (!el.disabled && el.value.trim() !== "") fd.append(el.dataset.text, el.value.trim());
  }
  const box = cropBox();
  if (box.some((v, i) => Math.abs(v - [0, 0, 1, 1][i]) > 1e-9)) fd.append("crop", box.map((v) => +v.toFixed(4)).join(","));
  return fd;
}

// ---- progress

function showProgress(on) {
  $("progress").hidden = !on;
  if (on) {
    $("viewer-empty").hidden = true;
    $("steps").innerHTML = "";
    for (const key of Object.keys(STAGE_NAMES)) {
      const li = document.createElement("li");
      li.dataset.stage = key;
      li.textContent = STAGE_NAMES[key];
      $("steps").appendChild(li);
    }
    started = performance.now();
    clearInterval(clock);
    clock = setInterval(() => { $("progress-time").textContent = ((performance.now() - started) / 1000).toFixed(1) + " s"; }, 100);
  } else {
    clearInterval(clock);
  }
}

function render(status) {
  const stages = status.stages || Object.keys(STAGE_NAMES);
  $("bar").style.width = Math.round(status.progress * 100) + "%";
  if (status.status === "queued") {
    const place = status.queue_position; // 1 = next to start
    $("progress-title").textContent = place > 1 ? `Waiting: ${place - 1} ahead in the queue` : "Waiting: next in the queue";
  } else if (status.status === "running") {
    $("progress-title").textContent = "Making the relief";
  }
  for (const li of $("steps").children) {
    const i = stages.indexOf(li.dataset.stage);
    li.className = status.status === "done" || i < status.done ? "done" : (status.status === "running" && li.dataset.stage === status.stage ? "active" : "");
  }
}

function follow(id) {
  stopFollowing();
  if (window.EventSource) {
    source = new EventSource(`/api/jobs/${id}/events`);
    source.addEventListener("status", (e) => {
      const s = JSON.parse(e.data);
      render(s);
      if (s.status === "done" || s.status === "failed") { stopFollowing(); finish(s); }
    });
    // the stream's end, if no final status came with it: the job's own status says how it ended
    source.addEventListener("end", () => { stopFollowing(); if (document.body.dataset.job === "running") poll(id); });
    source.onerror = () => { stopFollowing(); poll(id); };
  } else {
    poll(id);
  }
}

function poll(id) {
  pollTimer = setTimeout(async () => {
    try {
      const r = await fetch(`/api/jobs/${id}`);
      if (r.status === 404) { fail("The job is gone: the server restarted, or it was kept its hour and deleted."); return; }
      const s = await r.json();
      render(s);
      if (s.status === "done" || s.status === "failed") finish(s); else poll(id);
    } catch (e) { poll(id); }
  }, 500);
}

function stopFollowing() {
  if (source) { source.close(); source = null; }
  clearTimeout(pollTimer);
}

function emptyStage(text) {
  if (viewer) viewer.clear();
  $("viewer-empty").classList.remove("failed");
  $("viewer-help").hidden = true;
  $("viewer-empty").hidden = false;
  if (viewer) $("viewer-empty").querySelector("p").textContent = text || EMPTY_TEXT;
  $("result").hidden = true;
  $("results").hidden = true;
}

function fail(text) {
  showProgress(false);
  document.body.dataset.job = "failed";
  emptyStage(text);
  $("viewer-empty").classList.add("failed");
  say(text);
  setButton();
}

// A failed job's message, as a person needs it: what went wrong and what to do.
function failure(s) {
  const o = s.options || sent || {};
  if (s.error_kind === "no_face" && /^nothing to sculpt/.test(s.error || "")) {
    return sentence(s.error); // blank, or a subject too thin: as the command line says it
  }
  if (s.error_kind === "no_face" && o.face !== undefined && o.face !== "largest" && !o.require_face) {
    return `${s.error}. A face was asked for by its number (“Which face”, under More relief settings); ` +
      "choose “The largest” to let a photo without a face be sculpted as its main subject.";
  }
  if (s.error_kind === "no_face" && o.require_face) {
    return "No face was found in this photo, and “Refuse a photo without a face” is on. Use a photo with the whole face, " +
      "frontal and well lit, or turn that setting off (under More relief settings) to sculpt the photo's main subject.";
  }
  if (s.error_kind === "no_face") return sentence(s.error);
  if (s.error_kind === "timeout") return "The relief took longer than the server allows. Try the quick working resolution.";
  return s.error || "The job failed.";
}

// A server's message as a sentence: a capital first, one full stop last.
const sentence = (t) => t.charAt(0).toUpperCase() + t.slice(1).replace(/\.?$/, ".");

// ---- results

const fmtBytes = (n) => (n >= 2 ** 20 ? `${(n / 2 ** 20).toFixed(1)} MB` : `${Math.max(1, Math.round(n / 1024))} kB`);
const mm = (v) => String(Number(v.toFixed(v >= 10 ? 1 : 2)));

function describe(s) {
  const o = s.options, m = s.mesh, methods = table ? table.methods : [];
  const outline = (table ? table.outlines.find((x) => x.name === o.shape).label : o.shape).toLowerCase();
  const method = (methods.find((x) => x.name === o.method) || { label: o.method }).label.replace(/ \(.*\)/, "");
  const parts = [];
  if (m) {
    parts.push(`${o.die ? "Die for a " : ""}${outline}, ${m.size_mm.map(mm).join(" × ")} mm (${mm(m.base_mm)} mm base, relief ${mm(m.depth_mm)} mm${o.shape === "coin" ? `, rim ${mm(o.rim_mm)} mm` : ""})`);
    parts.push(`${m.triangles.toLocaleString("en")} triangles, ${fmtBytes(m.bytes)} STL` +
      (m.decimated ? `, within ${m.deviation_mm.max.toFixed(4)} mm of the full surface` : ", every triangle kept"));
    parts.push(m.watertight ? "watertight" : "NOT watertight");
  }
  const face = s.result.face_found ?? !(s.result.warnings || []).some((w) => /no face found/.test(w));
  parts.push(`${face ? "Portrait" : "Subject"}, method “${method}”, ${s.result.width} × ${s.result.height} heights`);
  parts.push(`made in ${s.elapsed_s.toFixed(1)} s`);
  const text = parts.join(" · ");
  return text.charAt(0).toUpperCase() + text.slice(1);
}

async function finish(s) {
  if (s.status === "failed") { fail(failure(s)); return; }
  current = s;
  const base = `/api/jobs/${s.id}`;
  await optionsReady.catch(() => {});
  await viewerReady;
  $("viewer-empty").hidden = true;
  try {
    if (viewer && s.mesh) {
      const r = await fetch(`${base}/files/preview.bin`);
      if (!r.ok) throw new Error(`preview: HTTP ${r.status}`);
      viewer.setMesh(await r.arrayBuffer());
      viewer.setExaggeration(+$("exag").value);
      $("viewer-help").hidden = false;
    }
  } catch (e) {
    say("The 3D view could not be shown: " + e.message);
  }
  showProgress(false);
  for (const a of document.querySelectorAll(".dl")) {
    a.href = a.dataset.format ? `${base}/download/${a.dataset.format}` : `${base}/files/${a.dataset.file}`;
  }
  $("render-img").src = `${base}/files/render.png`;
  $("sheet-img").src = `${base}/files/sheet.png`;
  $("results").hidden = false;
  $("summary").textContent = describe(s);
  if (s.result.frame && file && file === madeFrom) { frameFit = s.result.frame; drawFraming(); }
  const warnings = s.result.warnings || [];
  $("notice").hidden = !warnings.length;
  $("notice").textContent = warnings.map((w) => (/no face found/.test(w)
    ? "No face was found, so this is a relief of the photo's main subject. For a portrait, use a photo with the whole face, frontal."
    : w)).join(" ");
  $("result").hidden = false;
  document.body.dataset.job = "done";
  history.replaceState(null, "", `#job=${s.id}`);
  setButton();
}

form.addEventListener("submit", async (e) => {
  e.preventDefault();
  if (!file) return;
  await optionsReady;
  const bad = checkNumbers();
  if (bad) { say(bad); return; }
  say("");
  stopFollowing();
  current = null;
  document.body.dataset.job = "running";
  setButton();
  emptyStage();
  $("viewer-empty").hidden = true;
  showProgress(true);
  if (narrow()) $("viewer").scrollIntoView({ behavior: "smooth" });
  let r;
  try {
    const fd = formData();
    madeFrom = file;
    sent = { face: fd.get("face"), require_face: fd.get("require_face") === "true" };
    r = await fetch("/api/jobs", { method: "POST", body: fd });
  } catch (err) {
    fail("The server could not be reached.");
    return;
  }
  const body = await r.json().catch(() => ({}));
  if (r.status === 202) {
    render(body);
    follow(body.id);
    return;
  }
  const detail = typeof body.detail === "string" ? body.detail : "";
  if (r.status === 503) fail(`The server is busy. Try again in about ${r.headers.get("Retry-After") || "a few"} seconds.`);
  else if (r.status === 413 || r.status === 415) { // refused: that photo cannot be made again either
    fail(detail ? sentence(detail) : r.status === 413 ? "The photo is too large." : "That file is not a picture this server can read.");
    clearPhoto();
  }
  else if (r.status === 422) fail(`A setting is out of range: ${detail}`);
  else fail(detail || `The server refused the photo (HTTP ${r.status}).`);
});

// ---- viewer tools

for (const b of document.querySelectorAll(".swatch")) {
  b.addEventListener("click", () => {
    for (const o of document.querySelectorAll(".swatch")) o.classList.toggle("active", o === b);
    if (viewer) viewer.setMaterial(b.dataset.material);
  });
}
// 0° = from the right, 90° = from above (as the viewer measures it), in words a maker uses
const SIDES = ["right", "upper right", "above", "upper left", "left", "lower left", "below", "lower right"];
function showLight(az, el) {
  $("az-out").textContent = SIDES[Math.round(az / 45) % 8];
  $("az-out").title = Math.round(az) + "°";
  $("el-out").textContent = Math.round(el) + "°";
}
function lightFromSliders() {
  const az = +$("light-az").value, el = +$("light-el").value;
  showLight(az, el);
  if (viewer) viewer.setLight(az, el);
}
$("light-az").addEventListener("input", lightFromSliders);
$("light-el").addEventListener("input", lightFromSliders);
$("exag").addEventListener("change", () => viewer && viewer.setExaggeration(+$("exag").value));
$("reset").addEventListener("click", () => viewer && viewer.resetView());
$("front").addEventListener("click", () => viewer && viewer.front());
$("save-png").addEventListener("click", async () => {
  if (!viewer || !viewer.hasRelief) { say("Make a relief first; then its view can be saved.", "info"); return; }
  const blob = await viewer.snapshot();
  const a = document.createElement("a");
  a.href = URL.createObjectURL(blob);
  a.download = `basrelief-view-${current ? current.id.slice(0, 8) : "relief"}.png`;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(a.href), 5000);
});
$("delete").addEventListener("click", async () => {
  if (!current) return;
  await fetch(`/api/jobs/${current.id}`, { method: "DELETE" }).catch(() => {});
  current = null;
  history.replaceState(null, "", location.pathname);
  document.body.dataset.job = "idle";
  emptyStage("The relief and its files were deleted from the server.");
  setButton();
});
lightFromSliders();
drawFraming();
setButton();
if (window.matchMedia("(pointer: coarse)").matches) { // a touch screen has no Shift key and no right button
  $("viewer-help").textContent = "Drag to turn · Pinch to zoom · Two fingers to move · The light: the sliders below";
}

// A reopened job's settings, back in the form, so what is shown is what would be made again.
function applyOptions(o) {
  const pick = (name, value) => {
    const el = form.querySelector(`input[name=${name}][value="${value}"]`);
    if (el) el.checked = true;
  };
  pick("method", o.method); pick("region", o.region); pick("shape", o.shape); pick("die", String(o.die));
  $("npr").checked = o.npr;
  $("require-face").checked = o.require_face;
  for (const [id, v] of [["size", o.frame_size], ["alignment", o.alignment], ["face", String(o.face)]]) {
    if ([...$(id).options].some((x) => x.value === v)) $(id).value = v;
  }
  for (const el of form.querySelectorAll("input[type=number][data-name]")) {
    const v = o[el.dataset.name];
    if (v !== undefined) el.value = v === null ? "" : v;
  }
  for (const el of form.querySelectorAll("[data-text]")) {
    const v = o[el.dataset.text];
    if (v !== undefined && v !== null) el.value = v;
  }
  if (o.crop) {
    const [x, y, w] = o.crop.split(",").map(Number);
    $("zoom").value = Math.round(100 / w);
    $("dx").value = Math.round((((1 - w) / 2 - x) / w) * 100);
    $("dy").value = Math.round(((y - (1 - w) / 2) / w) * 100);
  }
  $("methods").dispatchEvent(new Event("change"));
  $("regions").dispatchEvent(new Event("change"));
  updateMeshFields();
}
const narrow = () => window.matchMedia("(max-width: 980px)").matches;

// A reopened job's photo, from the server (it keeps it with the job's files), so it can be made again.
async function restorePhoto(s) {
  if (!s.links.photo) return;
  try {
    const r = await fetch(s.links.photo);
    if (!r.ok) return;
    const blob = await r.blob();
    showPhoto(new File([blob], s.source || "photo", { type: blob.type }));
    madeFrom = file;
    await pictureShown();
  } catch (e) { /* the relief is still shown; only making it again needs a photo chosen */ }
}

// Once the drop box's picture has loaded, or the browser has said it cannot show it (a TIFF).
const pictureShown = () => new Promise((done) => {
  const thumb = $("thumb");
  if (thumb.complete) { done(); return; }
  thumb.addEventListener("load", done, { once: true });
  thumb.addEventListener("error", done, { once: true });
});

// A page opened on #job=ID shows that job again (while the server still has it).
const m = /job=([A-Za-z0-9_-]{20,64})/.exec(location.hash);
if (m) {
  fetch(`/api/jobs/${m[1]}`).then((r) => (r.ok ? r.json() : null)).then((s) => {
    if (!s) { say("That job link has expired: the server keeps a relief for a limited time. Choose the photo again.", "info"); return; }
    optionsReady.then(async () => {
      if (s.options) applyOptions(s.options);
      await restorePhoto(s);
      if (narrow()) $("viewer").scrollIntoView();
      if (s.status === "done" || s.status === "failed") finish(s);
      else { document.body.dataset.job = "running"; setButton(); showProgress(true); render(s); follow(s.id); }
    });
  });
}
