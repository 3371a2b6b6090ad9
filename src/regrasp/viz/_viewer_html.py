"""The page `viewer.write_viewer` fills in: inline CSS and a small WebGL / Canvas-2D renderer.

Kept as a Python string (not a separate .html asset) so that it ships with the package
without any package-data configuration. `viewer.render_html` replaces the title mark
and the data mark (``/*__REGRASP_DATA__*/null``) with the plan's JSON.
"""

TEMPLATE = r"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>__REGRASP_TITLE__</title>
<style>
  html, body { margin: 0; height: 100%; overflow: hidden; background: #eef1f5;
               font: 13px/1.3 system-ui, -apple-system, "Segoe UI", Helvetica, Arial, sans-serif; color: #222; }
  #wrap { position: absolute; inset: 0 0 76px 0; }
  #view { width: 100%; height: 100%; display: block; cursor: grab; touch-action: none; }
  #view:active { cursor: grabbing; }
  #label { position: absolute; left: 12px; top: 10px; padding: 6px 10px; border-radius: 6px;
           background: rgba(255,255,255,0.85); box-shadow: 0 1px 3px rgba(0,0,0,0.15); }
  #label b { font-size: 14px; }
  #legend { position: absolute; right: 12px; top: 10px; padding: 6px 10px; border-radius: 6px;
            background: rgba(255,255,255,0.85); box-shadow: 0 1px 3px rgba(0,0,0,0.15); }
  #legend span.sw { display: inline-block; width: 10px; height: 10px; margin: 0 4px 0 10px; border-radius: 2px;
                    vertical-align: -1px; }
  #panel { position: absolute; left: 0; right: 0; bottom: 0; height: 76px; background: #fff;
           border-top: 1px solid #ccd; box-sizing: border-box; padding: 6px 12px; }
  #row { display: flex; align-items: center; gap: 10px; height: 30px; }
  #play { width: 70px; }
  #time { flex: 1; display: flex; flex-direction: column; }
  #slider { width: 100%; margin: 0; }
  #bands { display: flex; height: 14px; margin: 0 7px; border-radius: 3px; overflow: hidden; }
  #bands div { height: 100%; border-right: 2px solid #fff; box-sizing: border-box; cursor: pointer;
               font-size: 9px; color: #fff; overflow: hidden; white-space: nowrap; text-align: center; line-height: 14px; }
  #bands div.cur { outline: 2px solid #222; outline-offset: -2px; }
  #counter { font-variant-numeric: tabular-nums; min-width: 150px; text-align: right; }
  #hint { color: #667; font-size: 11px; margin-top: 4px; }
</style>
</head>
<body>
<div id="wrap"><canvas id="view"></canvas>
  <div id="label">loading…</div>
  <div id="legend"></div>
</div>
<div id="panel">
  <div id="row">
    <button id="play" type="button">▶ Play</button>
    <label>speed <select id="speed">
      <option value="0.25">¼×</option><option value="0.5">½×</option><option value="1" selected>1×</option>
      <option value="2">2×</option><option value="4">4×</option></select></label>
    <div id="time"><div id="bands"></div><input id="slider" type="range" min="0" max="0" step="1" value="0"></div>
    <span id="counter"></span>
  </div>
  <div id="hint">drag: rotate · shift/right-drag: pan · wheel: zoom · space: play/pause · ←/→: step · click a segment to jump</div>
</div>
<script>
(function () {
"use strict";
var D = /*__REGRASP_DATA__*/null;
var FPS = 30;  // waypoints per second at 1x
var MODE_COLORS = { regrasp: "#6b7fa8", slide: "#2a9d8f", transfer: "#e76f51" };

// ---------------------------------------------------------------- hash parameters
var P = {};
location.hash.replace(/^#/, "").split("&").forEach(function (kv) {
  if (!kv) return;
  var i = kv.indexOf("=");
  P[decodeURIComponent(i < 0 ? kv : kv.slice(0, i))] = i < 0 ? "1" : decodeURIComponent(kv.slice(i + 1));
});
var onlyRobot = P.only === "robot";

// ---------------------------------------------------------------- math (column-major 4x4)
function mul(a, b) {
  var o = new Float32Array(16);
  for (var c = 0; c < 4; c++) for (var r = 0; r < 4; r++) {
    var s = 0;
    for (var k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
    o[c * 4 + r] = s;
  }
  return o;
}
function perspective(fovy, aspect, near, far) {
  var f = 1 / Math.tan(fovy / 2), o = new Float32Array(16);
  o[0] = f / aspect; o[5] = f; o[10] = (far + near) / (near - far); o[11] = -1; o[14] = 2 * far * near / (near - far);
  return o;
}
function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
function norm(a) { var l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; }
function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
function lookAt(eye, target, up) {
  var z = norm(sub(eye, target)), x = norm(cross(up, z)), y = cross(z, x), o = new Float32Array(16);
  o[0] = x[0]; o[4] = x[1]; o[8] = x[2]; o[12] = -dot(x, eye);
  o[1] = y[0]; o[5] = y[1]; o[9] = y[2]; o[13] = -dot(y, eye);
  o[2] = z[0]; o[6] = z[1]; o[10] = z[2]; o[14] = -dot(z, eye);
  o[15] = 1;
  return o;
}
function poseMat(a, o) {  // x y z qx qy qz qw -> 4x4
  var x = a[o + 3], y = a[o + 4], z = a[o + 5], w = a[o + 6], m = new Float32Array(16);
  var n = Math.hypot(x, y, z, w) || 1; x /= n; y /= n; z /= n; w /= n;
  m[0] = 1 - 2 * (y * y + z * z); m[1] = 2 * (x * y + z * w); m[2] = 2 * (x * z - y * w);
  m[4] = 2 * (x * y - z * w); m[5] = 1 - 2 * (x * x + z * z); m[6] = 2 * (y * z + x * w);
  m[8] = 2 * (x * z + y * w); m[9] = 2 * (y * z - x * w); m[10] = 1 - 2 * (x * x + y * y);
  m[12] = a[o]; m[13] = a[o + 1]; m[14] = a[o + 2]; m[15] = 1;
  return m;
}
var IDENT = new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);

// ---------------------------------------------------------------- scene
var meshes = D.meshes.map(function (m) {
  var v = m.v, t = m.t, nt = t.length / 3;
  var pos = new Float32Array(nt * 9), nrm = new Float32Array(nt * 9);
  for (var i = 0; i < nt; i++) {
    var a = t[3 * i] * 3, b = t[3 * i + 1] * 3, c = t[3 * i + 2] * 3;
    var n = norm(cross([v[b] - v[a], v[b + 1] - v[a + 1], v[b + 2] - v[a + 2]],
                       [v[c] - v[a], v[c + 1] - v[a + 1], v[c + 2] - v[a + 2]]));
    var src = [a, b, c];
    for (var k = 0; k < 3; k++) for (var d = 0; d < 3; d++) {
      pos[9 * i + 3 * k + d] = v[src[k] + d];
      nrm[9 * i + 3 * k + d] = n[d];
    }
  }
  return { name: m.name, part: m.part, body: m.body, closed: !!m.c, v: v, t: t, pos: pos, nrm: nrm, count: nt * 3,
           color: D.colors[m.part] || [0.5, 0.5, 0.5] };
});
var NB = D.bodies, NF = D.frames;
var goalMat = D.goal ? poseMat(D.goal, 0) : null;
function bodyMat(frame, body) { return body < 0 ? IDENT : poseMat(D.poses, (frame * NB + body) * 7); }
function segmentAt(frame) {
  for (var i = D.segments.length - 1; i >= 0; i--) if (frame >= D.segments[i].start) return D.segments[i];
  return D.segments[0];
}

// ---------------------------------------------------------------- camera
var lo = D.bounds[0], hi = D.bounds[1];
var cam = {
  target: [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), Math.min(0.7, 0.5 * (lo[2] + hi[2]) + 0.05)],
  yaw: (P.yaw !== undefined ? +P.yaw : -62) * Math.PI / 180,
  pitch: (P.pitch !== undefined ? +P.pitch : 27) * Math.PI / 180,
  dist: P.dist !== undefined ? +P.dist : 1.2 * Math.hypot(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2]) + 0.4
};
if (P.target) {
  var tg = P.target.split(",").map(Number);
  if (tg.length === 3 && tg.every(isFinite)) cam.target = tg;
}
function eye() {
  var c = Math.cos(cam.pitch);
  return [cam.target[0] + cam.dist * c * Math.cos(cam.yaw), cam.target[1] + cam.dist * c * Math.sin(cam.yaw),
          cam.target[2] + cam.dist * Math.sin(cam.pitch)];
}
var LIGHT = norm([0.4, -0.3, 1.0]);
function shade(n, eyeDir) {  // two-sided: key light from above, fill from the camera
  var k = Math.abs(dot(n, LIGHT)), f = Math.abs(dot(n, eyeDir));
  return 0.28 + 0.45 * k + 0.35 * f;
}

// ---------------------------------------------------------------- renderers
var canvas = document.getElementById("view");
function makeGL() {
  if (P.renderer === "2d") return null;
  var gl = null;
  try {
    gl = canvas.getContext("webgl", { antialias: true, preserveDrawingBuffer: true }) ||
         canvas.getContext("experimental-webgl", { preserveDrawingBuffer: true });
  } catch (e) { gl = null; }
  if (!gl) return null;
  function shader(type, src) {
    var s = gl.createShader(type);
    gl.shaderSource(s, src); gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    return s;
  }
  var prog = gl.createProgram();
  gl.attachShader(prog, shader(gl.VERTEX_SHADER,
    "attribute vec3 p; attribute vec3 n; uniform mat4 M; uniform mat4 VP; varying vec3 vn;" +
    "void main() { vn = mat3(M) * n; gl_Position = VP * M * vec4(p, 1.0); }"));
  gl.attachShader(prog, shader(gl.FRAGMENT_SHADER,
    "precision mediump float; varying vec3 vn; uniform vec3 color; uniform vec3 L; uniform vec3 E; uniform float alpha;" +
    "void main() { vec3 n = normalize(vn); float s = 0.28 + 0.45 * abs(dot(n, L)) + 0.35 * abs(dot(n, E));" +
    " gl_FragColor = vec4(min(color * s, vec3(1.0)), alpha); }"));
  gl.linkProgram(prog);
  if (!gl.getProgramParameter(prog, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(prog));
  gl.useProgram(prog);
  var loc = { p: gl.getAttribLocation(prog, "p"), n: gl.getAttribLocation(prog, "n"),
              M: gl.getUniformLocation(prog, "M"), VP: gl.getUniformLocation(prog, "VP"),
              color: gl.getUniformLocation(prog, "color"), L: gl.getUniformLocation(prog, "L"),
              E: gl.getUniformLocation(prog, "E"), alpha: gl.getUniformLocation(prog, "alpha") };
  meshes.forEach(function (m) {
    m.bp = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, m.bp); gl.bufferData(gl.ARRAY_BUFFER, m.pos, gl.STATIC_DRAW);
    m.bn = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, m.bn); gl.bufferData(gl.ARRAY_BUFFER, m.nrm, gl.STATIC_DRAW);
  });
  gl.enableVertexAttribArray(loc.p); gl.enableVertexAttribArray(loc.n);
  gl.enable(gl.DEPTH_TEST);
  function drawMesh(m, M, color, alpha) {
    gl.uniformMatrix4fv(loc.M, false, M);
    gl.uniform3fv(loc.color, color); gl.uniform1f(loc.alpha, alpha);
    gl.bindBuffer(gl.ARRAY_BUFFER, m.bp); gl.vertexAttribPointer(loc.p, 3, gl.FLOAT, false, 0, 0);
    gl.bindBuffer(gl.ARRAY_BUFFER, m.bn); gl.vertexAttribPointer(loc.n, 3, gl.FLOAT, false, 0, 0);
    gl.drawArrays(gl.TRIANGLES, 0, m.count);
  }
  return {
    name: "webgl",
    draw: function (frame, VP, E, w, h) {
      gl.viewport(0, 0, w, h);
      gl.clearColor(0.933, 0.945, 0.961, 1); gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
      gl.uniformMatrix4fv(loc.VP, false, VP); gl.uniform3fv(loc.L, LIGHT); gl.uniform3fv(loc.E, E);
      gl.disable(gl.BLEND); gl.depthMask(true);
      meshes.forEach(function (m) {
        if (onlyRobot && m.part !== "robot") return;
        drawMesh(m, bodyMat(frame, m.body), m.color, 1);
      });
      if (goalMat && !onlyRobot) {  // the goal placement, as a ghost
        gl.enable(gl.BLEND); gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA); gl.depthMask(false);
        meshes.forEach(function (m) { if (m.part === "object") drawMesh(m, goalMat, [0.2, 0.75, 0.3], 0.35); });
        gl.depthMask(true); gl.disable(gl.BLEND);
      }
    }
  };
}
function make2D() {
  var ctx = canvas.getContext("2d");
  function col(c, s) {
    return "rgb(" + Math.round(255 * Math.min(1, c[0] * s)) + "," + Math.round(255 * Math.min(1, c[1] * s)) + "," +
           Math.round(255 * Math.min(1, c[2] * s)) + ")";
  }
  return {
    name: "canvas2d",
    draw: function (frame, VP, E, w, h) {
      ctx.fillStyle = "#eef1f5"; ctx.fillRect(0, 0, w, h);
      var tris = [];
      meshes.forEach(function (m) {
        if (onlyRobot && m.part !== "robot") return;
        var M = mul(VP, bodyMat(frame, m.body)), R = bodyMat(frame, m.body), v = m.v, nv = v.length / 3;
        var sx = new Float32Array(nv), sy = new Float32Array(nv), sz = new Float32Array(nv), ok = new Uint8Array(nv);
        for (var i = 0; i < nv; i++) {
          var x = v[3 * i], y = v[3 * i + 1], z = v[3 * i + 2];
          var cw = M[3] * x + M[7] * y + M[11] * z + M[15];
          ok[i] = cw > 1e-3 ? 1 : 0;
          sx[i] = ((M[0] * x + M[4] * y + M[8] * z + M[12]) / cw * 0.5 + 0.5) * w;
          sy[i] = (0.5 - (M[1] * x + M[5] * y + M[9] * z + M[13]) / cw * 0.5) * h;
          sz[i] = cw;
        }
        var t = m.t, closed = !!m.closed;
        for (var k = 0; k < t.length; k += 3) {
          var a = t[k], b = t[k + 1], c = t[k + 2];
          if (!(ok[a] && ok[b] && ok[c])) continue;
          // closed primitives are wound outward: drop their back faces (screen y points down)
          if (closed && (sx[b] - sx[a]) * (sy[c] - sy[a]) - (sy[b] - sy[a]) * (sx[c] - sx[a]) > 0) continue;
          var n = [m.nrm[3 * k], m.nrm[3 * k + 1], m.nrm[3 * k + 2]];
          n = [R[0] * n[0] + R[4] * n[1] + R[8] * n[2], R[1] * n[0] + R[5] * n[1] + R[9] * n[2],
               R[2] * n[0] + R[6] * n[1] + R[10] * n[2]];
          tris.push([m.part === "floor" ? 1e9 : sz[a] + sz[b] + sz[c], sx[a], sy[a], sx[b], sy[b], sx[c], sy[c], col(m.color, shade(n, E))]);
        }
      });
      tris.sort(function (p, q) { return q[0] - p[0]; });
      ctx.lineWidth = 0.6; ctx.lineJoin = "round";
      for (var i = 0; i < tris.length; i++) {
        var T = tris[i];
        ctx.beginPath(); ctx.moveTo(T[1], T[2]); ctx.lineTo(T[3], T[4]); ctx.lineTo(T[5], T[6]); ctx.closePath();
        ctx.fillStyle = T[7]; ctx.strokeStyle = T[7]; ctx.fill(); ctx.stroke();
      }
    }
  };
}
var R = null;
try { R = makeGL(); } catch (e) { console.warn("WebGL failed, using Canvas 2D:", e); R = null; }
if (!R) R = make2D();

// ---------------------------------------------------------------- state and UI
var slider = document.getElementById("slider"), label = document.getElementById("label"),
    counter = document.getElementById("counter"), playBtn = document.getElementById("play"),
    speedSel = document.getElementById("speed"), bands = document.getElementById("bands");
slider.max = String(NF - 1);
var state = { frame: 0, playing: false, last: 0, acc: 0 };
D.segments.forEach(function (s) {
  var b = document.createElement("div");
  b.style.flex = String(s.count);
  b.style.background = MODE_COLORS[s.mode] || "#888";
  b.title = "[" + s.index + "] " + s.mode + " / " + s.action + (s.holding ? " (holding)" : "");
  b.textContent = s.action;
  b.addEventListener("click", function () { setFrame(s.start); });
  bands.appendChild(b);
  s.el = b;
});
var legend = document.getElementById("legend");
[["robot", "robot"], ["object", "object"], ["obstacle", "obstacles"], ["table", "table"]].forEach(function (p) {
  var c = D.colors[p[0]];
  legend.innerHTML += '<span class="sw" style="background:rgb(' + c.map(function (x) { return Math.round(255 * x); }).join(",") +
                      ')"></span>' + p[1];
});
if (D.goal) legend.innerHTML += '<span class="sw" style="background:rgba(51,191,77,0.5)"></span>goal';

var curSeg = null;
function render() {
  var dpr = window.devicePixelRatio || 1;
  var w = Math.max(1, Math.round(canvas.clientWidth * dpr)), h = Math.max(1, Math.round(canvas.clientHeight * dpr));
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
  var e = eye();
  var VP = mul(perspective(40 * Math.PI / 180, w / h, 0.02, 50), lookAt(e, cam.target, [0, 0, 1]));
  R.draw(state.frame, VP, norm(sub(e, cam.target)), w, h);
  var s = segmentAt(state.frame);
  if (s !== curSeg) {
    if (curSeg) curSeg.el.classList.remove("cur");
    s.el.classList.add("cur");
    curSeg = s;
    label.innerHTML = "<b>segment " + s.index + " / " + (D.segments.length - 1) + ": " + s.mode + " · " + s.action +
                      "</b><br>holding: " + (s.holding ? "yes" : "no") + " · " + s.count + " waypoints · " +
                      D.scene + " (" + D.status + ")";
  }
  counter.textContent = "waypoint " + state.frame + " / " + (NF - 1);
  slider.value = String(state.frame);
  document.body.dataset.frame = String(state.frame);
}
var pending = false;
function requestRender() {
  if (pending) return;
  pending = true;
  requestAnimationFrame(function () { pending = false; render(); });
}
function setFrame(i) {
  i = Math.max(0, Math.min(NF - 1, Math.round(+i) || 0));
  state.frame = i;
  api.frame = i;
  render();
  return i;
}
function setPlaying(p) {
  state.playing = p && NF > 1;
  playBtn.textContent = state.playing ? "❚❚ Pause" : "▶ Play";
  if (state.playing) {
    if (state.frame >= NF - 1) state.frame = 0;
    state.last = performance.now(); state.acc = 0;
    requestAnimationFrame(tick);
  }
}
function tick(now) {
  if (!state.playing) return;
  state.acc += (now - state.last) / 1000 * FPS * (+speedSel.value);
  state.last = now;
  var steps = Math.floor(state.acc);
  if (steps > 0) {
    state.acc -= steps;
    setFrame(state.frame + steps);
    if (state.frame >= NF - 1) { setPlaying(false); return; }
  }
  requestAnimationFrame(tick);
}
playBtn.addEventListener("click", function () { setPlaying(!state.playing); });
slider.addEventListener("input", function () { setPlaying(false); setFrame(slider.value); });
window.addEventListener("keydown", function (ev) {
  if (ev.target && ev.target.tagName === "SELECT") return;
  if (ev.key === " ") { setPlaying(!state.playing); ev.preventDefault(); }
  else if (ev.key === "ArrowRight") { setPlaying(false); setFrame(state.frame + 1); ev.preventDefault(); }
  else if (ev.key === "ArrowLeft") { setPlaying(false); setFrame(state.frame - 1); ev.preventDefault(); }
});
var drag = null;
canvas.addEventListener("contextmenu", function (ev) { ev.preventDefault(); });
canvas.addEventListener("pointerdown", function (ev) {
  drag = { x: ev.clientX, y: ev.clientY, pan: ev.shiftKey || ev.button === 2 };
  canvas.setPointerCapture(ev.pointerId);
});
canvas.addEventListener("pointermove", function (ev) {
  if (!drag) return;
  var dx = ev.clientX - drag.x, dy = ev.clientY - drag.y;
  drag.x = ev.clientX; drag.y = ev.clientY;
  if (drag.pan) {
    var e = eye(), f = norm(sub(cam.target, e)), r = norm(cross(f, [0, 0, 1])), u = cross(r, f);
    var k = cam.dist * 0.0015;
    for (var i = 0; i < 3; i++) cam.target[i] += (-dx * r[i] + dy * u[i]) * k;
  } else {
    cam.yaw -= dx * 0.008;
    cam.pitch = Math.max(-1.45, Math.min(1.45, cam.pitch + dy * 0.008));
  }
  requestRender();
});
canvas.addEventListener("pointerup", function () { drag = null; });
canvas.addEventListener("wheel", function (ev) {
  cam.dist = Math.max(0.2, Math.min(20, cam.dist * Math.exp(ev.deltaY * 0.0012)));
  ev.preventDefault();
  requestRender();
}, { passive: false });
window.addEventListener("resize", requestRender);

var api = { setFrame: setFrame, frameCount: NF, frame: 0, ready: false, renderer: R.name,
            segments: D.segments.length, segmentAt: function (i) { return segmentAt(i); },
            play: function () { setPlaying(true); }, pause: function () { setPlaying(false); } };
window.regraspViewer = api;
setFrame(P.frame !== undefined ? P.frame : 0);
api.ready = true;
document.body.dataset.ready = "true";
document.body.dataset.renderer = R.name;
document.title = document.title + " [ready]";
if (P.play === "1") setPlaying(true);
})();
</script>
</body>
</html>
"""
