// Scene Workbench labelling canvas (anywidget ES module, vanilla JS, no imports).
//
// State synced with Python (traitlets): image_src, image_width, image_height,
// boxes [{x, y, w, h, label, partial, propagated}], polygons [{face, points}],
// classes, current_class, faces, current_face, mode, selected, status,
// frame_label. Edits are sent to Python as custom messages ({event: ...});
// Python applies them to the LabelSession (autosave, undo) and sends the
// authoritative boxes/polygons back.

const HANDLE = 6; // half size of a resize handle, canvas pixels
const FACE_COLORS = {
  floor: "#2ca02c", left: "#1f77b4", middle: "#ff7f0e", right: "#9467bd",
  ceiling: "#8c564b", object: "#e377c2",
};
const CLASS_COLORS = ["#e6194b", "#3cb44b", "#4363d8", "#f58231", "#911eb4",
  "#46f0f0", "#f032e6", "#bcf60c", "#008080"];

const HELP = "n/p next/previous frame · b box · g polygon · l layout · " +
  "1-9 class (box) or face (polygon) · Delete delete · f partial · a accept propagated · " +
  "ctrl+z/ctrl+y undo/redo · +/- zoom · 0 fit · space-drag pan · Enter close polygon · Esc cancel";

function el(tag, cls, text) {
  const e = document.createElement(tag);
  if (cls) e.className = cls;
  if (text !== undefined) e.textContent = text;
  return e;
}

function pointInPolygon(pt, poly) {
  let inside = false;
  for (let i = 0, j = poly.length - 1; i < poly.length; j = i++) {
    const [xi, yi] = poly[i], [xj, yj] = poly[j];
    if ((yi > pt[1]) !== (yj > pt[1]) &&
        pt[0] < ((xj - xi) * (pt[1] - yi)) / (yj - yi) + xi) inside = !inside;
  }
  return inside;
}

function render({ model, el: root }) {
  root.classList.add("wb-label");
  root.setAttribute("data-lm-suppress-shortcuts", "true");

  const toolbar = el("div", "wb-toolbar");
  const modeBar = el("span", "wb-group");
  const classBar = el("span", "wb-group wb-classes");
  const faceBar = el("span", "wb-group wb-faces");
  const zoomBar = el("span", "wb-group");
  toolbar.append(modeBar, classBar, faceBar, zoomBar);

  const wrap = el("div", "wb-canvas-wrap");
  const canvas = el("canvas", "wb-canvas");
  canvas.tabIndex = 0;
  wrap.append(canvas);
  const statusLine = el("div", "wb-status");
  const help = el("div", "wb-help", "Keys: " + HELP);
  root.append(toolbar, wrap, statusLine, help);

  const ctx = canvas.getContext("2d");
  const img = new Image();
  let imgReady = false;

  // view: canvas = image * scale + offset
  let view = { scale: 1, ox: 0, oy: 0, zoom: 1 };
  let drag = null;          // current mouse interaction
  let draft = [];           // polygon being drawn (image coords)
  let spaceDown = false;
  let hover = null;
  let localBoxes = null;    // optimistic copy while Python answers
  let localPolys = null;

  const boxes = () => localBoxes || model.get("boxes") || [];
  const polys = () => localPolys || model.get("polygons") || [];
  const send = (msg) => model.send(msg);

  function canvasWidth() {
    const w = root.clientWidth || 800;
    return Math.max(320, Math.min(w - 4, model.get("max_width") || 960));
  }

  function fit() {
    const W = model.get("image_width") || 1, H = model.get("image_height") || 1;
    const cw = canvasWidth();
    const base = cw / W;
    canvas.width = Math.round(cw);
    canvas.height = Math.round(H * base);
    view = { scale: base, ox: 0, oy: 0, zoom: 1, base };
    draw();
  }

  function zoomAt(factor, cx, cy) {
    const z = Math.min(16, Math.max(1, view.zoom * factor));
    const f = z / view.zoom;
    view.ox = cx - (cx - view.ox) * f;
    view.oy = cy - (cy - view.oy) * f;
    view.zoom = z;
    view.scale = view.base * z;
    if (z === 1) { view.ox = 0; view.oy = 0; }
    draw();
  }

  const toImage = (cx, cy) => [(cx - view.ox) / view.scale, (cy - view.oy) / view.scale];
  const toCanvas = (x, y) => [x * view.scale + view.ox, y * view.scale + view.oy];

  function eventPos(e) {
    const r = canvas.getBoundingClientRect();
    const sx = canvas.width / r.width, sy = canvas.height / r.height;
    return [(e.clientX - r.left) * sx, (e.clientY - r.top) * sy];
  }

  function clampImg(p) {
    const W = model.get("image_width"), H = model.get("image_height");
    return [Math.min(W, Math.max(0, p[0])), Math.min(H, Math.max(0, p[1]))];
  }

  function classColor(label) {
    const k = (model.get("classes") || []).indexOf(label);
    return CLASS_COLORS[(k < 0 ? 8 : k) % CLASS_COLORS.length];
  }

  // ------------------------------------------------------------------ drawing
  function draw() {
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = "#222";
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    ctx.setTransform(view.scale, 0, 0, view.scale, view.ox, view.oy);
    if (imgReady) ctx.drawImage(img, 0, 0, model.get("image_width"), model.get("image_height"));
    const lw = 1 / view.scale;
    const mode = model.get("mode");
    // polygons
    polys().forEach((p, k) => {
      const pts = p.points;
      if (!pts || pts.length < 2) return;
      ctx.beginPath();
      ctx.moveTo(pts[0][0], pts[0][1]);
      for (const q of pts.slice(1)) ctx.lineTo(q[0], q[1]);
      ctx.closePath();
      const c = FACE_COLORS[p.face] || "#ccc";
      ctx.globalAlpha = mode === "box" ? 0.12 : 0.25;
      ctx.fillStyle = c;
      ctx.fill();
      ctx.globalAlpha = 1;
      ctx.lineWidth = (k === model.get("selected_polygon") ? 3 : 1.5) * lw;
      ctx.strokeStyle = c;
      ctx.stroke();
      if (mode === "layout") {
        ctx.fillStyle = "#fff";
        for (const q of pts) ctx.fillRect(q[0] - HANDLE * lw, q[1] - HANDLE * lw,
          2 * HANDLE * lw, 2 * HANDLE * lw);
      }
    });
    // boxes
    const sel = model.get("selected");
    boxes().forEach((b, k) => {
      const c = classColor(b.label);
      ctx.lineWidth = (k === sel ? 3 : 2) * lw;
      ctx.strokeStyle = c;
      ctx.setLineDash(b.propagated ? [6 * lw, 4 * lw] : b.partial ? [2 * lw, 2 * lw] : []);
      ctx.strokeRect(b.x, b.y, b.w, b.h);
      ctx.setLineDash([]);
      ctx.font = `${12 * lw}px sans-serif`;
      const tag = b.label + (b.partial ? " (partial)" : "") + (b.propagated ? " (propagated)" : "");
      ctx.fillStyle = c;
      ctx.fillRect(b.x, b.y - 14 * lw, ctx.measureText(tag).width + 6 * lw, 14 * lw);
      ctx.fillStyle = "#fff";
      ctx.fillText(tag, b.x + 3 * lw, b.y - 3 * lw);
      if (k === sel && mode === "box") {
        ctx.fillStyle = "#fff";
        for (const [hx, hy] of handles(b)) {
          ctx.fillRect(hx - HANDLE * lw, hy - HANDLE * lw, 2 * HANDLE * lw, 2 * HANDLE * lw);
        }
      }
    });
    // interaction previews
    if (drag && drag.kind === "draw") {
      const [x0, y0] = drag.start, [x1, y1] = drag.cur;
      ctx.lineWidth = 2 * lw;
      ctx.strokeStyle = classColor(model.get("current_class"));
      ctx.strokeRect(Math.min(x0, x1), Math.min(y0, y1), Math.abs(x1 - x0), Math.abs(y1 - y0));
    }
    if (draft.length) {
      ctx.lineWidth = 2 * lw;
      ctx.strokeStyle = FACE_COLORS[model.get("current_face")] || "#fff";
      ctx.beginPath();
      ctx.moveTo(draft[0][0], draft[0][1]);
      for (const q of draft.slice(1)) ctx.lineTo(q[0], q[1]);
      if (hover) ctx.lineTo(hover[0], hover[1]);
      ctx.stroke();
      ctx.fillStyle = "#fff";
      for (const q of draft) ctx.fillRect(q[0] - 3 * lw, q[1] - 3 * lw, 6 * lw, 6 * lw);
    }
    ctx.setTransform(1, 0, 0, 1, 0, 0);
  }

  function handles(b) {
    const { x, y, w, h } = b;
    return [[x, y], [x + w / 2, y], [x + w, y], [x + w, y + h / 2], [x + w, y + h],
      [x + w / 2, y + h], [x, y + h], [x, y + h / 2]];
  }

  function hitHandle(b, p) {
    const r = HANDLE / view.scale * 1.5;
    const hs = handles(b);
    for (let k = 0; k < hs.length; k++) {
      if (Math.abs(hs[k][0] - p[0]) <= r && Math.abs(hs[k][1] - p[1]) <= r) return k;
    }
    return -1;
  }

  function hitBox(p) {
    // smallest box containing the point wins (nested boxes stay selectable)
    let best = -1, area = Infinity;
    boxes().forEach((b, k) => {
      if (p[0] >= b.x && p[0] <= b.x + b.w && p[1] >= b.y && p[1] <= b.y + b.h &&
          b.w * b.h < area) { best = k; area = b.w * b.h; }
    });
    return best;
  }

  function resized(b, k, p) {
    let x0 = b.x, y0 = b.y, x1 = b.x + b.w, y1 = b.y + b.h;
    if ([0, 6, 7].includes(k)) x0 = p[0];
    if ([2, 3, 4].includes(k)) x1 = p[0];
    if ([0, 1, 2].includes(k)) y0 = p[1];
    if ([4, 5, 6].includes(k)) y1 = p[1];
    return { ...b, x: Math.min(x0, x1), y: Math.min(y0, y1),
      w: Math.abs(x1 - x0), h: Math.abs(y1 - y0) };
  }

  // ------------------------------------------------------------------ mouse
  canvas.addEventListener("mousedown", (e) => {
    canvas.focus();
    const c = eventPos(e);
    const p = clampImg(toImage(...c));
    if (spaceDown || e.button === 1) {
      drag = { kind: "pan", last: c };
      return;
    }
    const mode = model.get("mode");
    if (mode === "box") {
      const sel = model.get("selected");
      const bs = boxes();
      if (sel >= 0 && sel < bs.length) {
        const hk = hitHandle(bs[sel], p);
        if (hk >= 0) { drag = { kind: "resize", index: sel, handle: hk, orig: bs[sel], cur: p }; return; }
      }
      const k = hitBox(p);
      if (k >= 0) {
        model.set("selected", k);
        model.save_changes();
        drag = { kind: "move", index: k, start: p, orig: bs[k], cur: p };
      } else {
        model.set("selected", -1);
        model.save_changes();
        drag = { kind: "draw", start: p, cur: p };
      }
      draw();
    } else if (mode === "polygon") {
      if (draft.length >= 3) {
        const [fx, fy] = toCanvas(...draft[0]);
        if (Math.hypot(fx - c[0], fy - c[1]) <= 8) { closePolygon(); return; }
      }
      draft.push(p);
      draw();
    } else if (mode === "layout") {
      const r = HANDLE / view.scale * 1.5;
      for (const poly of polys()) {
        for (const q of poly.points) {
          if (Math.abs(q[0] - p[0]) <= r && Math.abs(q[1] - p[1]) <= r) {
            drag = { kind: "vertex", from: [q[0], q[1]], cur: p, orig: JSON.parse(JSON.stringify(polys())) };
            return;
          }
        }
      }
      let hit = -1;
      polys().forEach((poly, k) => { if (pointInPolygon(p, poly.points)) hit = k; });
      model.set("selected_polygon", hit);
      model.save_changes();
      draw();
    }
  });

  canvas.addEventListener("mousemove", (e) => {
    const c = eventPos(e);
    const p = clampImg(toImage(...c));
    hover = p;
    if (!drag) { if (draft.length) draw(); return; }
    if (drag.kind === "pan") {
      view.ox += c[0] - drag.last[0];
      view.oy += c[1] - drag.last[1];
      drag.last = c;
      draw();
      return;
    }
    drag.cur = p;
    if (drag.kind === "move") {
      const dx = p[0] - drag.start[0], dy = p[1] - drag.start[1];
      localBoxes = model.get("boxes").map((b, k) => k === drag.index ?
        { ...b, x: drag.orig.x + dx, y: drag.orig.y + dy } : b);
    } else if (drag.kind === "resize") {
      localBoxes = model.get("boxes").map((b, k) => k === drag.index ?
        resized(drag.orig, drag.handle, p) : b);
    } else if (drag.kind === "vertex") {
      const [fx, fy] = drag.from;
      localPolys = drag.orig.map((poly) => ({ ...poly, points: poly.points.map((q) =>
        (Math.abs(q[0] - fx) < 1e-6 && Math.abs(q[1] - fy) < 1e-6) ? [p[0], p[1]] : q) }));
    }
    draw();
  });

  function endDrag() {
    if (!drag) return;
    const d = drag;
    drag = null;
    if (d.kind === "draw") {
      const [x0, y0] = d.start, [x1, y1] = d.cur;
      const w = Math.abs(x1 - x0), h = Math.abs(y1 - y0);
      if (w * view.scale >= 4 && h * view.scale >= 4) {
        const b = { x: Math.min(x0, x1), y: Math.min(y0, y1), w, h,
          label: model.get("current_class"), partial: false, propagated: false };
        localBoxes = [...model.get("boxes"), b];
        send({ event: "box_add", box: b });
        // select the new box at once: a key pressed before Python answers (1-9, f,
        // Delete) acts on it; messages reach Python in order, after box_add
        model.set("selected", localBoxes.length - 1);
        model.save_changes();
      }
    } else if (d.kind === "move" || d.kind === "resize") {
      const b = localBoxes && localBoxes[d.index];
      if (b && (b.x !== d.orig.x || b.y !== d.orig.y || b.w !== d.orig.w || b.h !== d.orig.h)) {
        send({ event: d.kind === "move" ? "box_move" : "box_resize", index: d.index,
          box: { x: b.x, y: b.y, w: b.w, h: b.h } });
      } else localBoxes = null;
    } else if (d.kind === "vertex") {
      if (d.cur[0] !== d.from[0] || d.cur[1] !== d.from[1]) {
        send({ event: "vertex_move", from: d.from, to: d.cur });
      } else localPolys = null;
    }
    draw();
  }
  canvas.addEventListener("mouseup", endDrag);
  canvas.addEventListener("mouseleave", () => { hover = null; endDrag(); });
  canvas.addEventListener("dblclick", (e) => {
    if (model.get("mode") === "polygon" && draft.length >= 3) { e.preventDefault(); closePolygon(); }
  });
  canvas.addEventListener("wheel", (e) => {
    e.preventDefault();
    const c = eventPos(e);
    zoomAt(e.deltaY < 0 ? 1.25 : 0.8, c[0], c[1]);
  }, { passive: false });

  function closePolygon() {
    // a double click adds the same vertex twice: drop repeats
    const pts = draft.filter((q, k) => k === 0 ||
      Math.hypot(q[0] - draft[k - 1][0], q[1] - draft[k - 1][1]) > 0.5);
    draft = [];
    if (pts.length >= 3) {
      localPolys = [...model.get("polygons"), { face: model.get("current_face"), points: pts }];
      send({ event: "polygon_add", face: model.get("current_face"), points: pts });
    }
    draw();
  }

  // ------------------------------------------------------------------ keys
  function setMode(m) {
    draft = [];
    model.set("mode", m);
    model.save_changes();
  }

  canvas.addEventListener("keydown", (e) => {
    const k = e.key;
    const ctrl = e.ctrlKey || e.metaKey;
    let handled = true;
    const mode = model.get("mode");
    if (ctrl && (k === "z" || k === "Z") && !e.shiftKey) send({ event: "undo" });
    else if (ctrl && (k === "y" || ((k === "z" || k === "Z") && e.shiftKey))) send({ event: "redo" });
    else if (ctrl) handled = false;
    else if (k === "n" || k === "ArrowRight") send({ event: "nav", delta: 1 });
    else if (k === "p" || k === "ArrowLeft") send({ event: "nav", delta: -1 });
    else if (k === "b") setMode("box");
    else if (k === "g") setMode("polygon");
    else if (k === "l") setMode("layout");
    else if (k === "+" || k === "=") zoomAt(1.25, canvas.width / 2, canvas.height / 2);
    else if (k === "-") zoomAt(0.8, canvas.width / 2, canvas.height / 2);
    else if (k === "0") fit();
    else if (k === " ") spaceDown = true;
    else if (k === "Escape") { draft = []; drag = null; localBoxes = null; draw(); }
    else if (k === "Enter" && draft.length >= 3) closePolygon();
    else if (k === "a") send({ event: "accept" });
    else if (k === "f" && model.get("selected") >= 0) send({ event: "box_partial", index: model.get("selected") });
    else if (k === "Delete" || k === "Backspace") {
      if (draft.length) { draft.pop(); draw(); }
      else if (mode === "box" && model.get("selected") >= 0) {
        send({ event: "box_delete", index: model.get("selected") });
      } else if (mode !== "box" && model.get("selected_polygon") >= 0) {
        send({ event: "polygon_delete", index: model.get("selected_polygon") });
      }
    } else if (/^[1-9]$/.test(k)) {
      const n = parseInt(k, 10) - 1;
      if (mode === "box") {
        const cls = model.get("classes") || [];
        if (n < cls.length) {
          model.set("current_class", cls[n]);
          model.save_changes();
          const sel = model.get("selected");
          if (sel >= 0) send({ event: "box_relabel", index: sel, label: cls[n] });
        }
      } else {
        const faces = model.get("faces") || [];
        if (n < faces.length) { model.set("current_face", faces[n]); model.save_changes(); }
      }
    } else handled = false;
    if (handled) { e.preventDefault(); e.stopPropagation(); }
  });
  canvas.addEventListener("keyup", (e) => {
    if (e.key === " ") { spaceDown = false; e.preventDefault(); e.stopPropagation(); }
  });

  // ------------------------------------------------------------------ toolbar
  function button(label, title, onClick, active) {
    const b = el("button", "wb-btn" + (active ? " wb-active" : ""), label);
    b.title = title;
    b.addEventListener("click", (e) => { e.preventDefault(); onClick(); canvas.focus(); });
    return b;
  }

  function renderToolbar() {
    const mode = model.get("mode");
    modeBar.replaceChildren(
      button("Box (b)", "draw, select, move, resize boxes", () => setMode("box"), mode === "box"),
      button("Polygon (g)", "click vertices, Enter or click the first vertex to close",
        () => setMode("polygon"), mode === "polygon"),
      button("Layout (l)", "drag the corners of the room's faces", () => setMode("layout"),
        mode === "layout"));
    const cls = model.get("classes") || [];
    classBar.replaceChildren(...cls.map((c, k) => {
      const b = button(`${k + 1} ${c}`, "class for new boxes (relabels the selected box)", () => {
        model.set("current_class", c);
        model.save_changes();
        const sel = model.get("selected");
        if (sel >= 0) send({ event: "box_relabel", index: sel, label: c });
      }, c === model.get("current_class"));
      b.style.borderColor = classColor(c);
      return b;
    }));
    classBar.style.display = mode === "box" ? "" : "none";
    const faces = model.get("faces") || [];
    faceBar.replaceChildren(...faces.map((f, k) => {
      const b = button(`${k + 1} ${f}`, "face of the next polygon", () => {
        model.set("current_face", f);
        model.save_changes();
      }, f === model.get("current_face"));
      b.style.borderColor = FACE_COLORS[f] || "#ccc";
      return b;
    }));
    faceBar.style.display = mode === "box" ? "none" : "";
    zoomBar.replaceChildren(
      button("−", "zoom out (-)", () => zoomAt(0.8, canvas.width / 2, canvas.height / 2)),
      button("+", "zoom in (+)", () => zoomAt(1.25, canvas.width / 2, canvas.height / 2)),
      button("fit", "fit the image (0)", fit));
  }

  function renderStatus() {
    statusLine.textContent = `${model.get("frame_label") || ""}  ${model.get("status") || ""}`;
  }

  // ------------------------------------------------------------------ model events
  function loadImage() {
    imgReady = false;
    const src = model.get("image_src");
    if (!src) { draw(); return; }
    img.onload = () => { imgReady = true; root.dataset.imageLoaded = src.length; draw(); };
    img.src = src;
  }
  model.on("change:image_src", () => { draft = []; loadImage(); });
  model.on("change:image_width change:image_height", fit);
  model.on("change:boxes", () => { localBoxes = null; draw(); });
  model.on("change:polygons", () => { localPolys = null; draw(); });
  model.on("change:selected change:selected_polygon", draw);
  model.on("change:revision", () => { localBoxes = null; localPolys = null; draw(); });
  model.on("change:mode change:classes change:current_class change:faces change:current_face",
    () => { renderToolbar(); draw(); });
  model.on("change:status change:frame_label", renderStatus);

  renderToolbar();
  renderStatus();
  fit();
  loadImage();
  const ro = new ResizeObserver(() => { if (Math.abs(canvasWidth() - canvas.width) > 2) fit(); });
  ro.observe(root);
  root.dataset.ready = "1";
  return () => ro.disconnect();
}

export default { render };
