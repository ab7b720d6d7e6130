/* islandkit viewer: an island's glb drawn with WebGL2, orbit controls, layers and cell picking.
 *
 * Part of islandkit (MIT licence, see LICENSE beside this file); no third-party code.
 *
 * The page holds three blocks written by exporters/html.py:
 *   #island-meta   JSON: the island (name, seed, cells), the cell columns, the layers, the biome colours,
 *                  and where the mesh is (embedded, or the sibling files to fetch)
 *   #island-glb    base64 of the viewer glb (KHR_mesh_quantization; _CELL_ID per vertex), when embedded
 *   #island-cells  base64 of the cell values: one little-endian float32 column per meta.columns entry
 * Layers other than biome are drawn from a per-cell colour texture looked up by each vertex's cell id,
 * so every cell shows exactly one colour, as in the biome texture; a click renders the cell ids into an
 * offscreen buffer and reads the pixel under the pointer.
 * The address's fragment may choose the first view: #layer=height&relief=2&cell=123.
 * window.islandViewer exposes the state (ready, error, layer, picked, frames) and setLayer(key),
 * pickAt(x, y), cellValues(id) and view() (the camera's eye and target in metres) for scripts and tests.
 */
(function () {
  'use strict';

  const state = window.islandViewer = { ready: false, error: null, layer: null, picked: null, frames: 0 };
  const $ = (id) => document.getElementById(id);

  function showStatus(text, isError) {
    const el = $('status');
    el.textContent = text;
    el.hidden = !text;
    el.classList.toggle('error', !!isError);
  }

  function fail(message) {
    state.error = message;
    showStatus(message, true);
  }

  // -- data ------------------------------------------------------------------------------------------

  function base64Block(id) {
    const text = $(id).textContent.replace(/\s+/g, '');
    const bin = atob(text);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out.buffer;
  }

  class PageError extends Error {}

  async function loadBuffers(meta) {
    if (meta.source.embedded) return [base64Block('island-glb'), base64Block('island-cells')];
    if (location.protocol === 'file:') {
      // Chromium refuses fetch() of a file:// URL, so do not try (it would only log an error).
      const folder = decodeURIComponent(location.pathname.replace(/\/[^/]*$/, '')) || '.';
      throw new PageError(`This island is large: its mesh is in ${decodeURIComponent(meta.source.glb)} beside this ` +
        `page, and a browser does not let a page opened from a file read another file. ` +
        `Open it through a local server: islandkit view ${folder}`);
    }
    const get = async (uri) => {
      const response = await fetch(uri);
      if (!response.ok) throw new PageError(`${decodeURIComponent(uri)}: HTTP ${response.status}`);
      return response.arrayBuffer();
    };
    return Promise.all([get(meta.source.glb), get(meta.source.cells)]);
  }

  function parseGlb(buffer) {
    const dv = new DataView(buffer);
    if (buffer.byteLength < 20 || dv.getUint32(0, true) !== 0x46546C67) throw new PageError('the mesh is not a GLB file');
    let offset = 12, json = null, bin = null;
    while (offset + 8 <= buffer.byteLength) {
      const length = dv.getUint32(offset, true), type = dv.getUint32(offset + 4, true);
      const start = offset + 8;
      if (type === 0x4E4F534A) json = JSON.parse(new TextDecoder().decode(new Uint8Array(buffer, start, length)));
      else if (type === 0x004E4942) bin = new Uint8Array(buffer, start, length);
      offset = start + length;
    }
    if (!json || !bin) throw new PageError('the GLB file has no JSON or no binary chunk');
    return { doc: json, bin };
  }

  // -- small matrix helpers (column-major, as WebGL reads them) ---------------------------------------

  function perspective(fovy, aspect, near, far) {
    const f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
    return [f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1, 0, 0, 2 * far * near * nf, 0];
  }

  function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
  function cross(a, b) { return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]; }
  function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
  function normalize(a) { const l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; }

  function lookAt(eye, target, up) {
    const z = normalize(sub(eye, target)), x = normalize(cross(up, z)), y = cross(z, x);
    return [x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0, -dot(x, eye), -dot(y, eye), -dot(z, eye), 1];
  }

  function multiply(a, b) {
    const out = new Array(16);
    for (let c = 0; c < 4; c++) for (let r = 0; r < 4; r++) {
      let s = 0;
      for (let k = 0; k < 4; k++) s += a[k * 4 + r] * b[c * 4 + k];
      out[c * 4 + r] = s;
    }
    return out;
  }

  // -- WebGL ----------------------------------------------------------------------------------------

  const VERTEX_SHADER = `#version 300 es
layout(location = 0) in vec3 a_position;
layout(location = 1) in vec3 a_normal;
layout(location = 2) in vec2 a_uv;
layout(location = 3) in float a_cell;
uniform mat4 u_viewProj;
uniform vec3 u_translation;
uniform vec3 u_scale;
uniform float u_relief;
uniform float u_lift;
out vec3 v_world;
out vec3 v_normal;
out vec2 v_uv;
flat out int v_cell;
void main() {
  vec3 p = u_translation + u_scale * a_position;
  p.y = p.y * u_relief + u_lift;
  v_world = p;
  vec3 n = a_normal / u_scale;  // normals of a scaled node: inverse-transpose of a diagonal scale
  n.y /= u_relief;
  v_normal = n;
  v_uv = a_uv;
  v_cell = int(floor(a_cell + 0.5));
  gl_Position = u_viewProj * vec4(p, 1.0);
}`;

  const FRAGMENT_SHADER = `#version 300 es
precision highp float;
precision highp int;
uniform int u_mode;            // 0 texture, 1 cell colours, 2 plain colour, 3 cell ids (picking)
uniform bool u_hasNormal;
uniform sampler2D u_texture;
uniform sampler2D u_cells;
uniform int u_cellsWidth;
uniform int u_nCells;
uniform vec4 u_color;
uniform vec3 u_light;
uniform int u_picked;
in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
flat in int v_cell;
out vec4 outColor;
void main() {
  if (u_mode == 3) {
    int id = v_cell + 1;       // 0 is "no cell"
    outColor = vec4(float(id & 255), float((id >> 8) & 255), float((id >> 16) & 255), 255.0) / 255.0;
    return;
  }
  // Without NORMAL (the quantized terraced mesh) the faces are flat: their normal from the derivatives.
  vec3 n = u_hasNormal ? normalize(v_normal) : normalize(cross(dFdx(v_world), dFdy(v_world)));
  if (u_hasNormal && !gl_FrontFacing) n = -n;
  vec3 base;
  if (u_mode == 2) base = u_color.rgb;
  else if (v_cell < 0 || v_cell >= u_nCells) base = vec3(0.42, 0.38, 0.33);
  else if (u_mode == 0) base = texture(u_texture, v_uv).rgb;
  else base = texelFetch(u_cells, ivec2(v_cell % u_cellsWidth, v_cell / u_cellsWidth), 0).rgb;
  if (u_mode != 2 && v_cell == u_picked && v_cell >= 0) base = mix(base, vec3(1.0, 0.85, 0.2), 0.6);
  float light = 0.42 + 0.58 * max(dot(n, u_light), 0.0);
  outColor = vec4(base * light, u_mode == 2 ? u_color.a : 1.0);
}`;

  function compile(gl, type, source) {
    const shader = gl.createShader(type);
    gl.shaderSource(shader, source);
    gl.compileShader(shader);
    if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(shader));
    return shader;
  }

  function program(gl) {
    const p = gl.createProgram();
    gl.attachShader(p, compile(gl, gl.VERTEX_SHADER, VERTEX_SHADER));
    gl.attachShader(p, compile(gl, gl.FRAGMENT_SHADER, FRAGMENT_SHADER));
    gl.linkProgram(p);
    if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(p));
    const uniforms = {};
    const count = gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS);
    for (let i = 0; i < count; i++) {
      const name = gl.getActiveUniform(p, i).name;
      uniforms[name] = gl.getUniformLocation(p, name);
    }
    return { program: p, uniforms };
  }

  const SIZES = { SCALAR: 1, VEC2: 2, VEC3: 3, VEC4: 4 };
  const LOCATIONS = { POSITION: 0, NORMAL: 1, TEXCOORD_0: 2, _CELL_ID: 3 };

  /** Every primitive of the scene's nodes as a draw: a vertex array over the glb's own buffer views. */
  function uploadScene(gl, doc, bin) {
    const buffers = new Map();
    const glBuffer = (index, target) => {
      if (!buffers.has(index)) {
        const view = doc.bufferViews[index];
        const b = gl.createBuffer();
        gl.bindBuffer(target, b);
        gl.bufferData(target, bin.subarray(view.byteOffset || 0, (view.byteOffset || 0) + view.byteLength), gl.STATIC_DRAW);
        buffers.set(index, b);
      }
      return buffers.get(index);
    };
    const draws = [];
    const visit = (nodeIndex, parentName) => {
      const node = doc.nodes[nodeIndex];
      const name = parentName || node.name;
      if (node.mesh !== undefined) {
        for (const prim of doc.meshes[node.mesh].primitives) {
          const vao = gl.createVertexArray();
          gl.bindVertexArray(vao);
          for (const [semantic, location] of Object.entries(LOCATIONS)) {
            const index = prim.attributes[semantic];
            if (index === undefined) continue;
            const acc = doc.accessors[index];
            const view = doc.bufferViews[acc.bufferView];
            gl.bindBuffer(gl.ARRAY_BUFFER, glBuffer(acc.bufferView, gl.ARRAY_BUFFER));
            gl.enableVertexAttribArray(location);
            gl.vertexAttribPointer(location, SIZES[acc.type], acc.componentType, !!acc.normalized,
              view.byteStride || 0, acc.byteOffset || 0);
          }
          const indices = doc.accessors[prim.indices];
          gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, glBuffer(indices.bufferView, gl.ELEMENT_ARRAY_BUFFER));
          gl.bindVertexArray(null);
          draws.push({
            name, vao, count: indices.count, type: indices.componentType, offset: indices.byteOffset || 0,
            translation: node.translation || [0, 0, 0], scale: node.scale || [1, 1, 1],
            hasNormal: prim.attributes.NORMAL !== undefined, terrain: prim.attributes._CELL_ID !== undefined,
          });
        }
      }
      for (const child of node.children || []) visit(child, name);
    };
    for (const n of doc.scenes[doc.scene || 0].nodes) visit(n, null);
    return draws;
  }

  async function uploadTexture(gl, doc, bin) {
    const image = doc.images && doc.images[0];
    const texture = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, texture);
    if (!image || image.bufferView === undefined) {
      gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA, 1, 1, 0, gl.RGBA, gl.UNSIGNED_BYTE, new Uint8Array([128, 128, 128, 255]));
      return texture;
    }
    const view = doc.bufferViews[image.bufferView];
    const bytes = bin.subarray(view.byteOffset || 0, (view.byteOffset || 0) + view.byteLength);
    const bitmap = await createImageBitmap(new Blob([bytes], { type: image.mimeType || 'image/png' }),
      { premultiplyAlpha: 'none', colorSpaceConversion: 'none' });
    gl.bindTexture(gl.TEXTURE_2D, texture);
    // glTF puts UV (0, 0) at the image's top-left: the first row uploaded, so no flip.
    gl.pixelStorei(gl.UNPACK_FLIP_Y_WEBGL, false);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA, gl.RGBA, gl.UNSIGNED_BYTE, bitmap);
    gl.generateMipmap(gl.TEXTURE_2D);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.LINEAR_MIPMAP_LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.LINEAR);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
    return texture;
  }

  // -- layers ---------------------------------------------------------------------------------------

  function ramp(stops) {
    return (t) => {
      t = Math.min(1, Math.max(0, t));
      const x = t * (stops.length - 1), i = Math.min(stops.length - 2, Math.floor(x)), f = x - i;
      return stops[i].map((v, k) => v + (stops[i + 1][k] - v) * f);
    };
  }

  const LAND = ramp([[62, 128, 72], [150, 170, 90], [190, 165, 105], [135, 105, 80], [245, 245, 245]]);
  const SEA = ramp([[110, 175, 210], [20, 55, 120]]);
  const SCHEMES = {
    wet: ramp([[246, 240, 215], [150, 205, 210], [50, 120, 190], [20, 40, 120]]),
    temperature: ramp([[45, 80, 180], [150, 190, 230], [245, 245, 235], [240, 170, 90], [185, 35, 30]]),
    flow: ramp([[238, 236, 228], [140, 190, 225], [40, 100, 200], [10, 25, 110]]),
  };

  function finiteRange(values) {
    let lo = Infinity, hi = -Infinity;
    for (const v of values) if (Number.isFinite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; }
    return lo <= hi ? [lo, hi] : [0, 0];
  }

  function hashColour(id) {
    // A stable, well-spread colour per id: golden-ratio hue steps, two lightness bands.
    const h = (id * 0.6180339887) % 1, l = id % 2 ? 0.62 : 0.48, s = 0.55;
    const f = (n) => {
      const k = (n + h * 12) % 12;
      return 255 * (l - s * Math.min(l, 1 - l) * Math.max(-1, Math.min(k - 3, 9 - k, 1)));
    };
    return [f(0), f(8), f(4)];
  }

  /** RGB of every cell in ``layer`` and the legend that explains them. */
  function layerColours(layer, values) {
    const n = values.length, rgb = new Uint8Array(n * 4);
    let legend;
    const put = (i, c) => { rgb[4 * i] = c[0]; rgb[4 * i + 1] = c[1]; rgb[4 * i + 2] = c[2]; rgb[4 * i + 3] = 255; };
    const missing = [170, 170, 170];
    if (layer.scheme === 'categorical') {
      const seen = new Set();
      for (let i = 0; i < n; i++) {
        const v = values[i];
        if (!(v >= 0)) { put(i, [205, 210, 215]); continue; }
        seen.add(v);
        put(i, hashColour(v));
      }
      legend = { text: `${seen.size} ${layer.title.toLowerCase()}s, one colour each; grey: none` };
    } else if (layer.scheme === 'height') {
      const [lo, hi] = finiteRange(values);
      for (let i = 0; i < n; i++) {
        const v = values[i];
        put(i, !Number.isFinite(v) ? missing : v >= 0 ? LAND(hi > 0 ? v / hi : 0) : SEA(lo < 0 ? v / lo : 0));
      }
      legend = { lo, hi, stops: [...[1, 0.5, 0].map((t) => SEA(t)), ...[0, 0.25, 0.5, 0.75, 1].map((t) => LAND(t))] };
    } else {
      // Flow spans orders of magnitude (a hillslope cell's own rain to a river mouth): a log
      // scale over the positive values, from the smallest to the largest; none is the lightest.
      const log = layer.scheme === 'flow';
      const f = log ? (v) => (v > 0 ? Math.log10(v) : NaN) : (v) => v;
      const [lo, hi] = finiteRange(Array.from(values, f));
      const colour = SCHEMES[layer.scheme] || SCHEMES.wet;
      for (let i = 0; i < n; i++) {
        const v = values[i], t = f(v);
        if (!Number.isFinite(v)) put(i, missing);
        else put(i, colour(!Number.isFinite(t) ? 0 : hi > lo ? (t - lo) / (hi - lo) : 0.5));
      }
      legend = log ? { lo: 10 ** lo, hi: 10 ** hi, log, stops: [0, 0.25, 0.5, 0.75, 1].map(colour) }
        : { lo, hi, log, stops: [0, 0.25, 0.5, 0.75, 1].map(colour) };
    }
    return { rgb, legend };
  }

  // -- the viewer -----------------------------------------------------------------------------------

  async function start() {
    const meta = JSON.parse($('island-meta').textContent);
    state.meta = meta;
    $('title').textContent = meta.name;
    $('subtitle').textContent = `seed ${meta.seed} \u00b7 ${meta.n_cells.toLocaleString('en')} cells \u00b7 ` +
      `${meta.size_m.toLocaleString('en', { maximumFractionDigits: 0 })} m across \u00b7 islandkit ${meta.islandkit_version}`;
    const canvas = $('view');
    const gl = canvas.getContext('webgl2', { antialias: true, preserveDrawingBuffer: true });
    if (!gl) throw new PageError('This browser has no WebGL2, which the viewer needs.');
    showStatus('Loading the island\u2026');
    const [glbBuffer, cellBuffer] = await loadBuffers(meta);
    const { doc, bin } = parseGlb(glbBuffer);
    const n = meta.n_cells;
    if (cellBuffer.byteLength !== 4 * n * meta.columns.length) throw new PageError('the cell values do not match the island');
    const columns = {};
    meta.columns.forEach((c, k) => { columns[c.name] = new Float32Array(cellBuffer, 4 * n * k, n); });

    const prog = program(gl);
    const draws = uploadScene(gl, doc, bin);
    const terrain = draws.filter((d) => d.terrain);
    const water = draws.filter((d) => !d.terrain);
    if (!terrain.length) throw new PageError('the mesh has no terrain with cell ids');
    const texture = await uploadTexture(gl, doc, bin);

    // The per-cell colour texture: cell k at texel (k % width, k / width).
    const cellsWidth = Math.min(2048, Math.max(1, n));
    const cellsHeight = Math.ceil(n / cellsWidth);
    const cellTexture = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, cellTexture);
    for (const p of [gl.TEXTURE_MIN_FILTER, gl.TEXTURE_MAG_FILTER]) gl.texParameteri(gl.TEXTURE_2D, p, gl.NEAREST);

    // The sea: a translucent square at 0 m over the terrain's extent.
    const t0 = terrain[0];
    const half = [Math.abs(t0.scale[0]), Math.abs(t0.scale[2])];
    const seaVao = gl.createVertexArray();
    gl.bindVertexArray(seaVao);
    const seaBuffer = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, seaBuffer);
    const cx = t0.translation[0], cz = t0.translation[2];
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array([cx - half[0], 0, cz - half[1], cx - half[0], 0, cz + half[1],
      cx + half[0], 0, cz + half[1], cx - half[0], 0, cz - half[1], cx + half[0], 0, cz + half[1], cx + half[0], 0, cz - half[1]]),
    gl.STATIC_DRAW);
    gl.enableVertexAttribArray(0);
    gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 0, 0);
    gl.bindVertexArray(null);
    // Attributes a vertex array leaves out read these constants.
    gl.vertexAttrib3f(1, 0, 1, 0);
    gl.vertexAttrib2f(2, 0, 0);
    gl.vertexAttrib1f(3, -1);

    const top = t0.translation[1] + Math.abs(t0.scale[1]);
    const radius = Math.hypot(half[0], half[1]);
    const home = { yaw: -0.55, pitch: 0.72, dist: radius * 1.75, target: [cx, 0, cz] };
    const cam = { ...home, target: [...home.target] };
    let relief = 1;
    let showWater = true;
    let layer = null;
    let dirty = false;

    function camera() {
      const w = canvas.width, h = canvas.height;
      const eye = [cam.target[0] + cam.dist * Math.cos(cam.pitch) * Math.sin(cam.yaw),
        cam.target[1] + cam.dist * Math.sin(cam.pitch),
        cam.target[2] + cam.dist * Math.cos(cam.pitch) * Math.cos(cam.yaw)];
      const proj = perspective(Math.PI / 4, w / Math.max(1, h), cam.dist * 0.02, cam.dist * 6 + top * relief);
      return { viewProj: multiply(proj, lookAt(eye, cam.target, [0, 1, 0])), eye };
    }

    function drawList(list, mode, colour, viewProj) {
      const u = prog.uniforms;
      gl.uniformMatrix4fv(u.u_viewProj, false, viewProj);
      gl.uniform1i(u.u_mode, mode);
      gl.uniform1f(u.u_relief, relief);
      if (colour) gl.uniform4fv(u.u_color, colour);
      for (const d of list) {
        gl.uniform3fv(u.u_translation, d.translation);
        gl.uniform3fv(u.u_scale, d.scale);
        gl.uniform1i(u.u_hasNormal, d.hasNormal ? 1 : 0);
        // Water lies on the terrain: lifted a hair (in metres, before the relief) so it is not hidden.
        gl.uniform1f(u.u_lift, d.terrain ? 0 : 0.02 * relief);
        gl.bindVertexArray(d.vao);
        gl.drawElements(gl.TRIANGLES, d.count, d.type, d.offset);
      }
      gl.bindVertexArray(null);
    }

    function resize() {
      const dpr = window.devicePixelRatio || 1;
      const w = Math.max(1, Math.round(canvas.clientWidth * dpr)), h = Math.max(1, Math.round(canvas.clientHeight * dpr));
      if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
    }

    function render() {
      dirty = false;
      resize();
      const { viewProj } = camera();
      gl.viewport(0, 0, canvas.width, canvas.height);
      gl.clearColor(0.93, 0.95, 0.97, 1);
      gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
      gl.enable(gl.DEPTH_TEST);
      gl.disable(gl.BLEND);
      gl.useProgram(prog.program);
      const u = prog.uniforms;
      gl.uniform3fv(u.u_light, normalize([-0.5, 0.8, -0.45]));  // from the north-west, high
      gl.uniform1i(u.u_nCells, n);
      gl.uniform1i(u.u_picked, state.picked === null ? -1 : state.picked);
      gl.uniform1i(u.u_cellsWidth, cellsWidth);
      gl.activeTexture(gl.TEXTURE0);
      gl.bindTexture(gl.TEXTURE_2D, texture);
      gl.uniform1i(u.u_texture, 0);
      gl.activeTexture(gl.TEXTURE1);
      gl.bindTexture(gl.TEXTURE_2D, cellTexture);
      gl.uniform1i(u.u_cells, 1);
      drawList(terrain, layer.column ? 1 : 0, null, viewProj);
      if (showWater) {
        gl.enable(gl.BLEND);
        gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
        gl.depthMask(false);
        gl.enable(gl.POLYGON_OFFSET_FILL);
        gl.polygonOffset(-1, -1);
        drawList(water, 2, [0.16, 0.45, 0.8, 0.85], viewProj);
        gl.disable(gl.POLYGON_OFFSET_FILL);
        gl.bindVertexArray(seaVao);
        gl.uniform3fv(u.u_translation, [0, 0, 0]);
        gl.uniform3fv(u.u_scale, [1, 1, 1]);
        gl.uniform1f(u.u_lift, 0);
        gl.uniform1i(u.u_hasNormal, 1);
        gl.uniform4fv(u.u_color, [0.18, 0.42, 0.66, 0.45]);
        gl.drawArrays(gl.TRIANGLES, 0, 6);
        gl.bindVertexArray(null);
        gl.depthMask(true);
      }
      state.frames += 1;
    }

    function requestRender() {
      if (!dirty) { dirty = true; requestAnimationFrame(render); }
    }

    // Picking: the terrain's cell ids (plus one) as colours in an offscreen buffer; one pixel read back.
    let pickTarget = null;
    function pickAt(x, y) {
      resize();
      const w = canvas.width, h = canvas.height;
      if (!pickTarget || pickTarget.w !== w || pickTarget.h !== h) {
        if (pickTarget) { gl.deleteFramebuffer(pickTarget.fb); gl.deleteTexture(pickTarget.tex); gl.deleteRenderbuffer(pickTarget.depth); }
        const tex = gl.createTexture();
        gl.bindTexture(gl.TEXTURE_2D, tex);
        gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA8, w, h, 0, gl.RGBA, gl.UNSIGNED_BYTE, null);
        const depth = gl.createRenderbuffer();
        gl.bindRenderbuffer(gl.RENDERBUFFER, depth);
        gl.renderbufferStorage(gl.RENDERBUFFER, gl.DEPTH_COMPONENT24, w, h);
        const fb = gl.createFramebuffer();
        gl.bindFramebuffer(gl.FRAMEBUFFER, fb);
        gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, tex, 0);
        gl.framebufferRenderbuffer(gl.FRAMEBUFFER, gl.DEPTH_ATTACHMENT, gl.RENDERBUFFER, depth);
        pickTarget = { fb, tex, depth, w, h };
      }
      const dpr = canvas.width / Math.max(1, canvas.clientWidth);
      const px = Math.floor(x * dpr), py = h - 1 - Math.floor(y * dpr);
      gl.bindFramebuffer(gl.FRAMEBUFFER, pickTarget.fb);
      gl.viewport(0, 0, w, h);
      gl.clearColor(0, 0, 0, 0);
      gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
      gl.enable(gl.DEPTH_TEST);
      gl.disable(gl.BLEND);
      gl.useProgram(prog.program);
      drawList(terrain, 3, null, camera().viewProj);
      const pixel = new Uint8Array(4);
      gl.readPixels(px, py, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, pixel);
      gl.bindFramebuffer(gl.FRAMEBUFFER, null);
      const id = pixel[0] + (pixel[1] << 8) + (pixel[2] << 16) - 1;
      return id >= 0 && id < n ? id : null;
    }

    function cellValues(id) {
      const out = {};
      for (const c of meta.columns) out[c.name] = columns[c.name][id];
      return out;
    }

    function formatValue(c, v) {
      if (!Number.isFinite(v)) return String(v);
      if (c.kind === 'bool') return v ? 'yes' : 'no';
      if (c.kind === 'category') return c.labels && c.labels[v] !== undefined ? `${c.labels[v]} (${v})` : String(v);
      if (c.kind === 'int') return String(v);
      const d = c.decimals !== null && c.decimals !== undefined ? Math.min(c.decimals, 6) : 4;
      return v.toFixed(d);
    }

    function showCell(id) {
      state.picked = id;
      requestRender();
      const panel = $('cell');
      if (id === null) {
        panel.hidden = false;
        panel.dataset.cell = '';
        $('cell-title').textContent = 'No cell here';
        $('cell-table').replaceChildren();
        return;
      }
      panel.hidden = false;
      panel.dataset.cell = String(id);
      $('cell-title').textContent = `Cell ${id}`;
      const rows = meta.columns.map((c) => {
        const tr = document.createElement('tr');
        const th = document.createElement('th');
        th.textContent = c.name;
        th.title = c.description || '';
        const td = document.createElement('td');
        td.textContent = formatValue(c, columns[c.name][id]) + (c.unit && c.kind === 'float' ? ` ${c.unit}` : '');
        tr.append(th, td);
        return tr;
      });
      $('cell-table').replaceChildren(...rows);
    }

    function drawLegend(legend) {
      const box = $('legend');
      box.replaceChildren();
      if (layer.key === 'biome') {
        for (const b of meta.biomes) {
          const row = document.createElement('div');
          const sw = document.createElement('span');
          sw.className = 'swatch';
          sw.style.background = b.color;
          row.append(sw, document.createTextNode(b.name));
          box.append(row);
        }
        return;
      }
      if (legend.text) { box.textContent = legend.text; return; }
      const bar = document.createElement('div');
      bar.className = 'bar';
      bar.style.background = `linear-gradient(to right, ${legend.stops.map((c) => `rgb(${c.map(Math.round).join(',')})`).join(',')})`;
      const labels = document.createElement('div');
      labels.className = 'bar-labels';
      const unit = layer.unit ? ` ${layer.unit}` : '';
      const fmt = (v) => Math.abs(v) >= 1e6 ? v.toExponential(2) : Math.abs(v) >= 100 ? v.toFixed(0) : v.toPrecision(3);
      labels.append(Object.assign(document.createElement('span'), { textContent: fmt(legend.lo) + unit }),
        Object.assign(document.createElement('span'), { textContent: (legend.log ? 'log scale, ' : '') + fmt(legend.hi) + unit }));
      box.append(bar, labels);
    }

    function setLayer(key) {
      const next = meta.layers.find((l) => l.key === key);
      if (!next) throw new Error(`no layer ${key}; layers: ${meta.layers.map((l) => l.key).join(', ')}`);
      layer = next;
      state.layer = key;
      let legend = null;
      if (layer.column) {
        const coloured = layerColours(layer, columns[layer.column]);
        const data = new Uint8Array(cellsWidth * cellsHeight * 4);
        data.set(coloured.rgb);
        gl.bindTexture(gl.TEXTURE_2D, cellTexture);
        gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
        gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA8, cellsWidth, cellsHeight, 0, gl.RGBA, gl.UNSIGNED_BYTE, data);
        legend = coloured.legend;
      }
      for (const b of document.querySelectorAll('#layers button')) b.classList.toggle('active', b.dataset.layer === key);
      drawLegend(legend);
      requestRender();
    }

    // The layer buttons and the other controls.
    const bar = $('layers');
    for (const l of meta.layers) {
      const b = document.createElement('button');
      b.type = 'button';
      b.dataset.layer = l.key;
      b.textContent = l.title;
      b.title = l.description || '';
      b.addEventListener('click', () => setLayer(l.key));
      bar.append(b);
    }
    $('water').addEventListener('change', (e) => { showWater = e.target.checked; requestRender(); });
    $('relief').addEventListener('change', (e) => { relief = Number(e.target.value) || 1; requestRender(); });
    $('reset').addEventListener('click', () => { Object.assign(cam, home, { target: [...home.target] }); requestRender(); });

    // Orbit controls: drag to turn, right-drag or shift-drag to pan, wheel to zoom, click to pick.
    let drag = null;
    canvas.addEventListener('contextmenu', (e) => e.preventDefault());
    canvas.addEventListener('pointerdown', (e) => {
      drag = { x: e.clientX, y: e.clientY, x0: e.clientX, y0: e.clientY, pan: e.button === 2 || e.shiftKey };
      canvas.setPointerCapture(e.pointerId);
    });
    canvas.addEventListener('pointermove', (e) => {
      if (!drag) return;
      const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      drag.x = e.clientX; drag.y = e.clientY;
      if (drag.pan) {
        const s = cam.dist * 1.2 / Math.max(1, canvas.clientHeight);
        const right = [Math.cos(cam.yaw), 0, -Math.sin(cam.yaw)], ahead = [-Math.sin(cam.yaw), 0, -Math.cos(cam.yaw)];
        for (let k = 0; k < 3; k++) cam.target[k] += (-dx * right[k] + dy * ahead[k]) * s;
      } else {
        cam.yaw -= dx * 0.006;
        cam.pitch = Math.min(1.55, Math.max(0.05, cam.pitch + dy * 0.006));
      }
      requestRender();
    });
    canvas.addEventListener('pointerup', (e) => {
      if (drag && Math.hypot(e.clientX - drag.x0, e.clientY - drag.y0) < 4) {
        const rect = canvas.getBoundingClientRect();
        showCell(pickAt(e.clientX - rect.left, e.clientY - rect.top));
      }
      drag = null;
    });
    canvas.addEventListener('wheel', (e) => {
      e.preventDefault();
      cam.dist = Math.min(radius * 8, Math.max(radius * 0.05, cam.dist * Math.exp(e.deltaY * 0.001)));
      requestRender();
    }, { passive: false });
    window.addEventListener('resize', requestRender);

    const view = () => ({ eye: camera().eye, target: [...cam.target], relief });
    Object.assign(state, { setLayer, pickAt, cellValues, showCell, view, render: requestRender });
    // A link may say what to show first: NAME.html#layer=height&relief=2&cell=123.
    const asked = new URLSearchParams(location.hash.slice(1));
    const askedRelief = asked.get('relief');
    if (askedRelief && $('relief').querySelector(`option[value="${CSS.escape(askedRelief)}"]`)) {
      $('relief').value = askedRelief;
      relief = Number(askedRelief);
    }
    const askedLayer = asked.get('layer');
    setLayer(meta.layers.some((l) => l.key === askedLayer) ? askedLayer : meta.layers[0].key);
    const askedCell = Number(asked.get('cell'));
    if (asked.has('cell') && Number.isInteger(askedCell) && askedCell >= 0 && askedCell < n) showCell(askedCell);
    showStatus('');
    state.ready = true;
  }

  window.addEventListener('DOMContentLoaded', () => {
    start().catch((e) => {
      if (e instanceof PageError) fail(e.message);
      else { fail(`The viewer failed: ${e.message}`); throw e; }
    });
  });
})();
