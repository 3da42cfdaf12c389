// The mixture record / watch page (docs/human-demos.md, "HTTP API"). Plain JavaScript, no
// libraries: polls GET /api/state, draws the grid on <canvas id="grid">, sends the
// demonstrator's choices (POST /api/action, /api/message, /api/start, /api/next) and, in watch
// mode, the viewer's controls (POST /api/control).
//
// For tests, window.mixtureView = {state, cells, selected} says what was drawn last:
// cells = [{kind: "robot" | "prey" | "fire", id, x, y, px, py}] with (px, py) the canvas pixel
// centre of each drawn item, selected = the selected robot's index; in watch mode also
// attentionLines = [{from, to, weight, x1, y1, x2, y2}] (sender -> receiver, canvas pixels).
'use strict';

(function () {
  const CANVAS_PX = 500;          // the grid's side in canvas pixels (cells are square)
  const FAST_POLL_MS = 150;       // while playing, in tick mode or while watching a playing team
  const SLOW_POLL_MS = 500;       // otherwise
  const RETRY_MS = 1000;          // after a failed poll

  const ACTION_KEYS = {
    ArrowUp: 0, w: 0, ArrowRight: 1, d: 1, ArrowDown: 2, s: 2, ArrowLeft: 3, a: 3,
    ' ': 4, e: 5, x: 5,
  };
  const ACTION_ARROWS = ['↑', '→', '↓', '←', '•'];

  // Robot classes: a distinct shape and colour each (fires are red/orange, prey gold).
  const CLASS_STYLE = {
    predator: {shape: 'circle', color: '#1f6fd1', label: 'predator'},
    capture: {shape: 'square', color: '#7b3fb3', label: 'capture'},
    perception: {shape: 'triangle', color: '#23984a', label: 'perception'},
    action: {shape: 'diamond', color: '#0b7285', label: 'action'},
  };
  const OTHER_STYLE = {shape: 'hexagon', color: '#555', label: 'robot'};

  const $ = (id) => document.getElementById(id);
  const canvas = $('grid');
  const ctx = canvas.getContext('2d');

  let state = null;
  let lastVersion = null;
  let selected = 0;
  let layout = [];                // drawn robots: {index, px, py, r}
  // Choices sent but maybe not in the polled state yet: robot -> {value, key}; key = round:step.
  const pendingAction = new Map();
  const pendingMessage = new Map();
  let tickBase = {key: null, at: 0};
  let stateAt = 0;                // performance.now() when the shown state arrived
  let pollTimer = null;

  window.mixtureView = {state: null, cells: [], selected: 0, attentionLines: []};

  // ---------------------------------------------------------------- helpers

  function stepKey(s) { return s ? `${s.round}:${s.step}:${s.status}` : ''; }
  function robots() { return (state && state.robots) || []; }
  function isRecord() { return state && state.mode !== 'watch'; }
  function isWatch() { return state && state.mode === 'watch'; }
  function styleOf(cls) { return CLASS_STYLE[cls] || OTHER_STYLE; }

  function chosenAction(i) {
    const r = robots()[i];
    if (!r) return -1;
    if (r.action !== undefined && r.action >= 0) return r.action;
    const p = pendingAction.get(i);
    return p && p.key === stepKey(state) ? p.value : -1;
  }
  function chosenMessage(i) {
    const r = robots()[i];
    if (!r) return -1;
    if (r.message !== undefined && r.message >= 0) return r.message;
    const p = pendingMessage.get(i);
    return p && p.key === stepKey(state) ? p.value : -1;
  }
  function isComplete(i) {
    return chosenAction(i) >= 0 && (!state.with_comm || chosenMessage(i) >= 0);
  }
  function symbol(m) {
    const syms = (state && state.comm_symbols) || [];
    return m >= 0 && m < syms.length ? syms[m] : (m >= 0 ? String(m) : '–');
  }
  function actionName(a) {
    const names = (state && state.actions) || [];
    return names[a] || String(a);
  }
  function robotLabel(i) {
    const r = robots()[i];
    return r ? `${r.id} (${i + 1})` : '–';
  }

  function showError(text) { $('error').textContent = text; }

  // ---------------------------------------------------------------- server

  // POSTs go one after another, in the order the demonstrator made them.
  let postChain = Promise.resolve();
  function post(verb, body) {
    const run = async () => {
      let res;
      try {
        res = await fetch(`api/${verb}`, {
          method: 'POST',
          headers: {'Content-Type': 'application/json'},
          body: JSON.stringify(body || {}),
        });
      } catch (err) {
        showError(`${verb}: cannot reach the server (${err.message})`);
        return {ok: false, status: 0, body: null};
      }
      let data = null;
      try { data = await res.json(); } catch (_) { data = null; }
      if (!res.ok) {
        const why = data && data.error ? data.error : res.statusText;
        showError(`${verb} (${res.status}): ${why}`);
      } else {
        showError('');
      }
      schedulePoll(0);
      return {ok: res.ok, status: res.status, body: data};
    };
    const p = postChain.then(run, run);
    postChain = p.catch(() => {});
    return p;
  }

  // One GET /api/state at a time, so that answers cannot arrive out of order (an older state
  // drawn over a newer one); a poll asked for while one is in flight runs right after it.
  let polling = false;
  let pollAgain = false;

  async function poll() {
    pollTimer = null;
    if (polling) { pollAgain = true; return; }
    polling = true;
    let next = SLOW_POLL_MS;
    try {
      const res = await fetch('api/state', {cache: 'no-store'});
      if (!res.ok) throw new Error(`HTTP ${res.status}`);
      const s = await res.json();
      if (s.version !== lastVersion || state === null) {
        lastVersion = s.version;
        setState(s);
      } else if (typeof s.next_tick_seconds === 'number' && state) {
        state.next_tick_seconds = s.next_tick_seconds;
        stateAt = performance.now();
      }
      if (/^cannot reach/.test($('error').textContent)) showError('');
      const fast = s.status === 'playing' || s.tick_seconds > 0 || (s.mode === 'watch' && s.playing);
      next = fast ? FAST_POLL_MS : SLOW_POLL_MS;
    } catch (err) {
      showError(`cannot reach the server (${err.message}); retrying`);
      next = RETRY_MS;
    }
    polling = false;
    if (pollAgain) {
      pollAgain = false;
      next = 0;
    }
    schedulePoll(next);
  }

  function schedulePoll(ms) {
    if (polling) {                   // the running poll schedules the next one
      if (ms === 0) pollAgain = true;
      return;
    }
    if (pollTimer !== null) {
      if (ms > 0) return;           // one is already due
      clearTimeout(pollTimer);
    }
    pollTimer = setTimeout(poll, ms);
  }

  function setState(s) {
    const oldKey = stepKey(state);
    state = s;
    stateAt = performance.now();
    const key = stepKey(s);
    if (key !== oldKey) {
      tickBase = {key, at: performance.now()};
      for (const m of [pendingAction, pendingMessage]) {
        for (const [i, p] of m) if (p.key !== key) m.delete(i);
      }
    }
    const n = robots().length;
    if (n > 0 && (selected < 0 || selected >= n)) selected = 0;
    render();
  }

  // ---------------------------------------------------------------- choices

  function select(i) {
    const n = robots().length;
    if (n === 0) return;
    selected = ((i % n) + n) % n;
    render();
  }

  // The next robot after `from` (cyclic) that still lacks a choice; -1 when all are done.
  function nextIncomplete(from) {
    const n = robots().length;
    for (let k = 1; k <= n; k++) {
      const i = (from + k) % n;
      if (!isComplete(i)) return i;
    }
    return -1;
  }

  function advanceAfterChoice(robot) {
    if (!isComplete(robot)) return;   // with comm: stay until the robot has both
    const next = nextIncomplete(robot);
    selected = next >= 0 ? next : 0;
  }

  function chooseAction(a) {
    if (!isRecord()) return;
    const i = selected;
    const r = robots()[i];
    if (!r) return;
    const key = stepKey(state);
    if (state.status === 'playing' && a >= 0 && a < r.num_actions) {
      pendingAction.set(i, {value: a, key});
      advanceAfterChoice(i);
    }
    render();
    post('action', {robot: r.index, action: a}).then((rep) => {
      if (!rep.ok) {
        const p = pendingAction.get(i);
        if (p && p.key === key && p.value === a) pendingAction.delete(i);
        render();
      }
    });
  }

  function chooseMessage(m) {
    if (!isRecord()) return;
    const i = selected;
    const r = robots()[i];
    if (!r) return;
    const key = stepKey(state);
    if (state.status === 'playing' && state.with_comm) {
      pendingMessage.set(i, {value: m, key});
      advanceAfterChoice(i);
    }
    render();
    post('message', {robot: r.index, message: m}).then((rep) => {
      if (!rep.ok) {
        const p = pendingMessage.get(i);
        if (p && p.key === key && p.value === m) pendingMessage.delete(i);
        render();
      }
    });
  }

  function startOrNext() {
    if (!isRecord()) return;
    if (state.status === 'ready') post('start', {});
    else if (state.status === 'round_over') post('next', {});
  }

  function control(command, value) {
    const body = {command};
    if (value !== undefined) body.value = value;
    post('control', body);
  }

  // ---------------------------------------------------------------- input

  document.addEventListener('keydown', (e) => {
    if (e.ctrlKey || e.metaKey || e.altKey) return;
    const tag = e.target && e.target.tagName;
    if (tag === 'INPUT' || tag === 'TEXTAREA' || tag === 'SELECT') return;
    if (!state) return;
    const key = e.key.length === 1 ? e.key.toLowerCase() : e.key;

    if (key === 'Tab') {
      e.preventDefault();
      select(selected + (e.shiftKey ? -1 : 1));
      return;
    }
    if (/^[1-9]$/.test(key)) {
      const i = Number(key) - 1;
      if (i < robots().length) select(i);
      e.preventDefault();
      return;
    }
    if (isWatch()) {
      if (key === ' ') {
        e.preventDefault();
        control(state.playing ? 'pause' : 'play');
      }
      return;
    }
    if (key === 'Enter') {
      e.preventDefault();
      startOrNext();
      return;
    }
    if (Object.prototype.hasOwnProperty.call(ACTION_KEYS, key)) {
      e.preventDefault();
      if (!e.repeat) chooseAction(ACTION_KEYS[key]);
    }
  });

  canvas.addEventListener('click', (e) => {
    const rect = canvas.getBoundingClientRect();
    const x = (e.clientX - rect.left) * (canvas.width / rect.width);
    const y = (e.clientY - rect.top) * (canvas.height / rect.height);
    let best = -1;
    let bestD = Infinity;
    for (const it of layout) {
      const d = Math.hypot(it.px - x, it.py - y);
      if (d <= it.r * 1.4 && d < bestD) { best = it.index; bestD = d; }
    }
    if (best >= 0) select(best);
  });

  for (const b of document.querySelectorAll('#action-buttons button')) {
    b.addEventListener('click', () => { b.blur(); chooseAction(Number(b.dataset.action)); });
  }
  $('start-btn').addEventListener('click', (e) => { e.currentTarget.blur(); post('start', {}); });
  $('next-btn').addEventListener('click', (e) => { e.currentTarget.blur(); post('next', {}); });
  $('play-btn').addEventListener('click', (e) => { e.currentTarget.blur(); control('play'); });
  $('pause-btn').addEventListener('click', (e) => { e.currentTarget.blur(); control('pause'); });
  $('step-btn').addEventListener('click', (e) => { e.currentTarget.blur(); control('step'); });
  const SPEEDS = [0.1, 0.25, 0.5, 1, 2, 4, 8, 16, 32, 50];
  const speed = $('speed');
  speed.max = String(SPEEDS.length - 1);
  speed.addEventListener('input', () => { $('speed-value').textContent = String(SPEEDS[Number(speed.value)]); });
  speed.addEventListener('change', () => { control('speed', SPEEDS[Number(speed.value)]); speed.blur(); });

  function buildPalette() {
    const pal = $('palette');
    const syms = state.comm_symbols || [];
    if (pal.dataset.built === syms.join('')) return;
    pal.textContent = '';
    syms.forEach((s, m) => {
      const b = document.createElement('button');
      b.type = 'button';
      b.tabIndex = -1;
      b.textContent = s;
      b.dataset.message = String(m);
      b.title = `message ${s} (${m})`;
      b.addEventListener('click', () => { b.blur(); chooseMessage(m); });
      pal.appendChild(b);
    });
    pal.dataset.built = syms.join('');
  }

  // ---------------------------------------------------------------- drawing

  function drawShape(c, shape, x, y, r, fill) {
    c.beginPath();
    if (shape === 'circle') {
      c.arc(x, y, r, 0, 2 * Math.PI);
    } else if (shape === 'square') {
      c.rect(x - r * 0.85, y - r * 0.85, r * 1.7, r * 1.7);
    } else if (shape === 'triangle') {
      c.moveTo(x, y - r * 1.05);
      c.lineTo(x + r * 1.0, y + r * 0.75);
      c.lineTo(x - r * 1.0, y + r * 0.75);
      c.closePath();
    } else if (shape === 'diamond') {
      c.moveTo(x, y - r * 1.1);
      c.lineTo(x + r * 1.1, y);
      c.lineTo(x, y + r * 1.1);
      c.lineTo(x - r * 1.1, y);
      c.closePath();
    } else {
      for (let k = 0; k < 6; k++) {
        const t = Math.PI / 6 + k * Math.PI / 3;
        const px = x + r * Math.cos(t);
        const py = y + r * Math.sin(t);
        if (k === 0) c.moveTo(px, py); else c.lineTo(px, py);
      }
      c.closePath();
    }
    c.fillStyle = fill;
    c.fill();
  }

  function drawStar(c, x, y, r) {
    c.beginPath();
    for (let k = 0; k < 10; k++) {
      const rr = k % 2 === 0 ? r : r * 0.45;
      const t = -Math.PI / 2 + k * Math.PI / 5;
      const px = x + rr * Math.cos(t);
      const py = y + rr * Math.sin(t);
      if (k === 0) c.moveTo(px, py); else c.lineTo(px, py);
    }
    c.closePath();
    c.fillStyle = '#f2b600';
    c.fill();
    c.lineWidth = 1.5;
    c.strokeStyle = '#6b4f00';
    c.stroke();
  }

  function drawFire(c, x, y, r) {
    const g = c.createRadialGradient(x, y + r * 0.3, r * 0.1, x, y, r);
    g.addColorStop(0, '#ffd23f');
    g.addColorStop(0.45, '#ff7a00');
    g.addColorStop(1, '#d62400');
    c.beginPath();
    c.moveTo(x, y - r);
    c.bezierCurveTo(x + r * 0.9, y - r * 0.2, x + r * 0.9, y + r * 0.9, x, y + r * 0.9);
    c.bezierCurveTo(x - r * 0.9, y + r * 0.9, x - r * 0.9, y - r * 0.2, x, y - r);
    c.fillStyle = g;
    c.fill();
  }

  function drawArrow(c, x, y, dir, len) {
    // dir: 0 up, 1 right, 2 down, 3 left
    const dx = [0, 1, 0, -1][dir];
    const dy = [-1, 0, 1, 0][dir];
    const x2 = x + dx * len;
    const y2 = y + dy * len;
    c.beginPath();
    c.moveTo(x, y);
    c.lineTo(x2, y2);
    c.lineWidth = Math.max(2, len * 0.16);
    c.strokeStyle = '#111';
    c.stroke();
    const h = len * 0.45;
    c.beginPath();
    c.moveTo(x2 + dx * h * 0.3, y2 + dy * h * 0.3);
    c.lineTo(x2 - dx * h + dy * h * 0.6, y2 - dy * h + dx * h * 0.6);
    c.lineTo(x2 - dx * h - dy * h * 0.6, y2 - dy * h - dx * h * 0.6);
    c.closePath();
    c.fillStyle = '#111';
    c.fill();
  }

  function draw() {
    const cells = [];
    layout = [];
    const n = Math.max(1, state.map_size | 0);
    const cell = Math.floor(CANVAS_PX / n);
    const side = cell * n;
    if (canvas.width !== side) { canvas.width = side; canvas.height = side; }
    ctx.clearRect(0, 0, side, side);
    ctx.fillStyle = '#ffffff';
    ctx.fillRect(0, 0, side, side);

    // vision-covered cells
    ctx.fillStyle = 'rgba(80, 140, 230, 0.16)';
    const shaded = new Set();
    for (const c of state.seen || []) {
      const k = `${c[0]},${c[1]}`;
      if (shaded.has(k)) continue;
      shaded.add(k);
      ctx.fillRect(c[0] * cell, c[1] * cell, cell, cell);
    }

    // grid
    ctx.strokeStyle = '#c8c8c8';
    ctx.lineWidth = 1;
    ctx.beginPath();
    for (let k = 0; k <= n; k++) {
      const p = Math.min(k * cell + 0.5, side - 0.5);
      ctx.moveTo(p, 0); ctx.lineTo(p, side);
      ctx.moveTo(0, p); ctx.lineTo(side, p);
    }
    ctx.stroke();

    // fires and prey
    (state.fires || []).forEach((f, i) => {
      const px = (f.x + 0.5) * cell;
      const py = (f.y + 0.5) * cell;
      drawFire(ctx, px, py, cell * 0.42);
      cells.push({kind: 'fire', id: i, x: f.x, y: f.y, px, py});
    });
    (state.prey || []).forEach((p, i) => {
      const px = (p.x + 0.5) * cell;
      const py = (p.y + 0.5) * cell;
      drawStar(ctx, px, py, cell * 0.42);
      cells.push({kind: 'prey', id: i, x: p.x, y: p.y, px, py});
    });

    // robots: several on one cell share it in a small sub-grid
    const byCell = new Map();
    for (const r of robots()) {
      const k = `${r.x},${r.y}`;
      if (!byCell.has(k)) byCell.set(k, []);
      byCell.get(k).push(r);
    }
    for (const group of byCell.values()) {
      const m = Math.ceil(Math.sqrt(group.length));
      const sub = cell / m;
      group.forEach((r, k) => {
        const px = r.x * cell + ((k % m) + 0.5) * sub;
        const py = r.y * cell + (Math.floor(k / m) + 0.5) * sub;
        const rad = sub * (m === 1 ? 0.3 : 0.34);
        layout.push({index: r.index, robot: r, px, py, r: rad});
        cells.push({kind: 'robot', id: r.index, x: r.x, y: r.y, px, py});
      });
    }

    // watch mode: attention lines (under the robots)
    const attentionLines = [];
    if (isWatch() && Array.isArray(state.attention)) {
      const pos = new Map(layout.map((it) => [it.index, it]));
      state.attention.forEach((row, recv) => {
        (row || []).forEach((w, send) => {
          if (recv === send || !(w > 0.02)) return;
          const a = pos.get(send);
          const b = pos.get(recv);
          if (!a || !b) return;
          // offset each direction sideways so that i->j and j->i both show
          const len = Math.hypot(b.px - a.px, b.py - a.py) || 1;
          const ox = -(b.py - a.py) / len * 3;
          const oy = (b.px - a.px) / len * 3;
          ctx.beginPath();
          ctx.moveTo(a.px + ox, a.py + oy);
          ctx.lineTo(b.px + ox, b.py + oy);
          ctx.lineWidth = 1 + 7 * Math.min(1, w);
          ctx.strokeStyle = `rgba(200, 40, 160, ${0.15 + 0.7 * Math.min(1, w)})`;
          ctx.stroke();
          attentionLines.push({from: send, to: recv, weight: w,
            x1: a.px + ox, y1: a.py + oy, x2: b.px + ox, y2: b.py + oy});
        });
      });
    }

    for (const it of layout) {
      const r = it.robot;
      const st = styleOf(r.class);
      const isSel = isRecord() && it.index === selected;   // watch mode selects nothing
      if (isSel) {
        ctx.beginPath();
        ctx.arc(it.px, it.py, it.r * 1.45, 0, 2 * Math.PI);
        ctx.fillStyle = 'rgba(255, 214, 0, 0.45)';
        ctx.fill();
        ctx.lineWidth = 3;
        ctx.strokeStyle = '#e0a800';
        ctx.stroke();
      }
      drawShape(ctx, st.shape, it.px, it.py, it.r, st.color);
      if (r.blind) {
        ctx.setLineDash([3, 3]);
        ctx.lineWidth = 1.5;
        ctx.strokeStyle = '#333';
        ctx.stroke();
        ctx.setLineDash([]);
      }
      ctx.fillStyle = '#fff';
      ctx.font = `bold ${Math.max(10, Math.round(it.r * 0.95))}px system-ui, sans-serif`;
      ctx.textAlign = 'center';
      ctx.textBaseline = 'middle';
      ctx.fillText(String(it.index + 1), it.px, it.py + (st.shape === 'triangle' ? it.r * 0.15 : 0));

      if (r.captured) {
        ctx.beginPath();
        ctx.arc(it.px + it.r * 0.9, it.py - it.r * 0.9, it.r * 0.42, 0, 2 * Math.PI);
        ctx.fillStyle = '#f2b600';
        ctx.fill();
        ctx.strokeStyle = '#6b4f00';
        ctx.lineWidth = 1.5;
        ctx.stroke();
        const cx = it.px + it.r * 0.9;
        const cy = it.py - it.r * 0.9;
        const q = it.r * 0.22;
        ctx.beginPath();
        ctx.moveTo(cx - q, cy);
        ctx.lineTo(cx - q * 0.2, cy + q * 0.8);
        ctx.lineTo(cx + q * 1.1, cy - q * 0.8);
        ctx.lineWidth = 2;
        ctx.strokeStyle = '#000';
        ctx.stroke();
      }

      if (isRecord()) {
        const a = chosenAction(it.index);
        if (a >= 0 && a < 4) {
          const dx = [0, 1, 0, -1][a];
          const dy = [-1, 0, 1, 0][a];
          drawArrow(ctx, it.px + dx * it.r * 1.0, it.py + dy * it.r * 1.0, a, it.r * 0.5);
        } else if (a === 4) {
          ctx.beginPath();
          ctx.arc(it.px, it.py + it.r * 1.35, Math.max(2.5, it.r * 0.16), 0, 2 * Math.PI);
          ctx.fillStyle = '#111';
          ctx.fill();
        } else if (a >= 5) {
          // the extra action (capture / extinguish): a small red burst under the robot
          const cx = it.px;
          const cy = it.py + it.r * 1.45;
          const q = Math.max(4, it.r * 0.3);
          ctx.beginPath();
          for (let k = 0; k < 4; k++) {
            const t = k * Math.PI / 4;
            ctx.moveTo(cx - q * Math.cos(t), cy - q * Math.sin(t));
            ctx.lineTo(cx + q * Math.cos(t), cy + q * Math.sin(t));
          }
          ctx.lineWidth = 2.5;
          ctx.strokeStyle = '#c00';
          ctx.stroke();
        }
      }
      if (state.with_comm && r.last_message !== undefined && r.last_message >= 0) {
        ctx.fillStyle = '#333';
        ctx.font = `bold ${Math.max(9, Math.round(it.r * 0.6))}px ui-monospace, monospace`;
        ctx.fillText(symbol(r.last_message), it.px - it.r * 1.05, it.py - it.r * 1.05);
      }
    }
    window.mixtureView = {state, cells, selected, attentionLines};
  }

  // ---------------------------------------------------------------- panels

  function fmt(v, digits) {
    if (v === null || v === undefined) return '–';
    if (typeof v === 'number' && !Number.isInteger(v)) return v.toFixed(digits === undefined ? 2 : digits);
    return String(v);
  }

  function roundText() {
    const total = state.rounds_total > 0 ? state.rounds_total : '∞';
    const shown = state.rounds_total > 0 ? Math.min(state.round + 1, state.rounds_total) : state.round + 1;
    return `round ${shown} of ${total}`;
  }

  function fireText() {
    const st = state.stats;
    if (!st || (state.domain !== 'fc' && state.domain !== 'sfc')) return '';
    return ` · fires found ${fmt(st.fires_found)}, extinguished ${fmt(st.fires_extinguished)}, ` +
      `burning ${fmt(st.fires_burning)}`;
  }

  function statusText() {
    if (isWatch()) {
      const ep = state.episodes_total > 0 ? `${state.episode + 1} of ${state.episodes_total}` : `${state.episode + 1}`;
      return `episode ${ep} · step ${state.step} / ${state.max_steps} · ` +
        `${state.status === 'finished' ? 'finished' : (state.playing ? 'playing' : 'paused')} (speed ${fmt(state.speed)}) · ` +
        `steps to win so far ${fmt(state.steps_to_win_so_far)}` + fireText();
    }
    const n = robots().length;
    let k = 0;
    for (let i = 0; i < n; i++) if (chosenAction(i) >= 0) k++;
    const what = {
      ready: 'press Start (Enter)',
      playing: 'playing',
      round_over: 'round over – press Next (Enter)',
      finished: 'all rounds done',
    }[state.status] || state.status;
    return `${roundText()} · step ${state.step} / ${state.max_steps} · selected ${robotLabel(selected)} · ` +
      `actions chosen ${k} of ${n}` + fireText() + ` · ${what}`;
  }

  function resultText(lr) {
    if (!lr) return '';
    const won = lr.won ? 'won' : 'not won';
    return `Round ${lr.round + 1}: ${won} in ${lr.steps} steps, score ${fmt(lr.score)}, ` +
      `steps to win ${fmt(lr.steps_to_win)}`;
  }

  function renderRoundTable() {
    const table = $('round-table');
    const rows = state.rounds || [];
    table.hidden = rows.length === 0;
    const body = table.tBodies[0];
    body.textContent = '';
    for (const r of rows) {
      const tr = document.createElement('tr');
      for (const v of [r.round + 1, r.won ? 'yes' : 'no', r.steps, fmt(r.score)]) {
        const td = document.createElement('td');
        td.textContent = String(v);
        tr.appendChild(td);
      }
      body.appendChild(tr);
    }
  }

  function renderRecordPanel() {
    const r = robots()[selected];
    $('sel-name').textContent = r ? `${r.id} (key ${selected + 1})` : '–';
    const playing = state.status === 'playing';
    const a = chosenAction(selected);
    for (const b of document.querySelectorAll('#action-buttons button')) {
      const act = Number(b.dataset.action);
      b.disabled = !playing || !r || act >= r.num_actions;
      b.classList.toggle('chosen', act === a);
    }
    const extra = $('extra-btn');
    const extraName = (state.actions || [])[5];
    extra.hidden = !extraName;
    extra.textContent = extraName ? `${extraName} (E / X)` : 'extra';

    const comm = !!state.with_comm;
    $('comm-box').hidden = !comm;
    document.body.classList.toggle('hidden-comm', !comm);
    if (comm) {
      buildPalette();
      const m = chosenMessage(selected);
      for (const b of document.querySelectorAll('#palette button')) {
        b.disabled = !playing;
        b.classList.toggle('chosen', Number(b.dataset.message) === m);
      }
    }

    const list = $('robot-list');
    list.textContent = '';
    robots().forEach((rb, i) => {
      const li = document.createElement('li');
      li.classList.toggle('selected', i === selected);
      li.dataset.robot = String(i);
      const sw = document.createElement('canvas');
      sw.width = 16; sw.height = 16; sw.className = 'swatch';
      drawShape(sw.getContext('2d'), styleOf(rb.class).shape, 8, 8, 6, styleOf(rb.class).color);
      li.appendChild(sw);
      const act = chosenAction(i);
      let text = `${i + 1}: ${rb.id}${rb.blind ? ' (blind)' : ''}${rb.captured ? ' – captured' : ''}` +
        ` · action ${act >= 0 ? actionName(act) : '–'}`;
      const span = document.createElement('span');
      span.textContent = text;
      li.appendChild(span);
      if (comm) {
        const msg = document.createElement('span');
        msg.className = 'msg';
        msg.textContent = `msg ${symbol(chosenMessage(i))} · last ${symbol(rb.last_message)}`;
        li.appendChild(msg);
      }
      li.addEventListener('click', () => select(i));
      list.appendChild(li);
    });
  }

  function renderWatchPanel() {
    const src = state.source ? ` · source ${state.source}` : '';
    $('watch-info').textContent = `episode ${state.episode + 1}` +
      (state.episodes_total > 0 ? ` of ${state.episodes_total}` : '') +
      ` · step ${state.step} / ${state.max_steps} · steps to win so far ${fmt(state.steps_to_win_so_far)}` + src +
      (state.last_round ? ` · last episode ${state.last_round.round + 1}: ${state.last_round.won ? 'won' : 'not won'} ` +
        `in ${state.last_round.steps} steps` : '') +
      (state.status === 'finished' ? ' · every episode played' : '');
    // after the last episode the server refuses play and step (409): nothing left to press
    const finished = state.status === 'finished';
    $('play-btn').disabled = !!state.playing || finished;
    $('pause-btn').disabled = !state.playing;
    $('step-btn').disabled = !!state.playing || finished;
    const speed = $('speed');
    if (document.activeElement !== speed && typeof state.speed === 'number') {
      let best = 0;
      SPEEDS.forEach((v, k) => { if (Math.abs(v - state.speed) < Math.abs(SPEEDS[best] - state.speed)) best = k; });
      speed.value = String(best);
      $('speed-value').textContent = fmt(state.speed);
    }
    const mv = state.message_vectors;
    const box = $('heat-box');
    box.hidden = !Array.isArray(mv);
    if (!Array.isArray(mv)) return;
    let maxAbs = 1e-9;
    for (const row of mv) for (const v of row || []) maxAbs = Math.max(maxAbs, Math.abs(v));
    const strips = $('heat-strips');
    strips.textContent = '';
    mv.forEach((row, i) => {
      const div = document.createElement('div');
      div.className = 'strip';
      const label = document.createElement('span');
      const rb = robots()[i];
      label.textContent = rb ? `${i + 1}: ${rb.id}` : `${i + 1}`;
      const c = document.createElement('canvas');
      const len = (row || []).length;
      const w = Math.max(4, Math.min(12, Math.floor(240 / Math.max(1, len))));
      c.width = Math.max(1, len * w);
      c.height = 14;
      const g = c.getContext('2d');
      (row || []).forEach((v, k) => {
        const t = Math.max(-1, Math.min(1, v / maxAbs));
        g.fillStyle = t >= 0 ? `rgba(214, 40, 40, ${t})` : `rgba(30, 90, 220, ${-t})`;
        g.fillRect(k * w, 0, w, 14);
      });
      div.appendChild(c);
      div.appendChild(label);
      strips.appendChild(div);
    });
  }

  function renderLegend() {
    const legend = $('legend');
    if (legend.dataset.built) return;
    const items = Object.values(CLASS_STYLE).map((st) => [st.label, (c) => drawShape(c, st.shape, 9, 9, 6, st.color)]);
    items.push(['prey', (c) => drawStar(c, 9, 9, 7)]);
    items.push(['fire', (c) => drawFire(c, 9, 9, 7)]);
    items.push(['seen', (c) => { c.fillStyle = 'rgba(80, 140, 230, 0.3)'; c.fillRect(1, 1, 16, 16); }]);
    for (const [label, paint] of items) {
      const span = document.createElement('span');
      const c = document.createElement('canvas');
      c.width = 18; c.height = 18;
      paint(c.getContext('2d'));
      span.appendChild(c);
      span.appendChild(document.createTextNode(label));
      legend.appendChild(span);
    }
    legend.dataset.built = '1';
  }

  function render() {
    if (!state) return;
    renderLegend();
    const watch = isWatch();
    $('mode-title').textContent = watch ? '– watching a team' : '– demonstrate the robot team';
    $('env-line').textContent = `${state.preset} (${state.domain}), ${state.map_size}×${state.map_size}, ` +
      `vision ${state.vision}, ${state.max_steps} steps, ${state.with_comm ? 'with' : 'no'} comm` +
      (state.tick_seconds > 0 ? `, a step every ${state.tick_seconds} s` : '') +
      (state.reveal ? ', everything revealed' : '');
    $('record-panel').hidden = watch;
    $('round-panel').hidden = watch;
    $('watch-panel').hidden = !watch;
    $('help-record').hidden = watch;
    $('help-watch').hidden = !watch;

    draw();
    $('status').textContent = statusText();
    const serverError = state.write_error || (watch ? state.error : '');
    $('server-error').textContent = serverError ? `server: ${serverError}` : '';

    if (!watch) {
      renderRecordPanel();
      $('start-btn').hidden = state.status !== 'ready';
      $('next-btn').hidden = state.status !== 'round_over';
      const res = $('result');
      if (state.status === 'round_over') {
        res.hidden = false;
        res.textContent = resultText(state.last_round);
      } else if (state.status === 'finished') {
        res.hidden = false;
        const rows = state.rounds || [];
        const won = rows.filter((r) => r.won).length;
        res.textContent = `All ${rows.length} rounds done (${won} won). Thank you – the demonstration ` +
          'is saved; you can close this page.';
      } else {
        res.hidden = true;
      }
      renderRoundTable();
      $('round-info').textContent = roundText() + (state.status === 'ready' && state.last_round && state.round > 0
        ? ` · last round: ${resultText(state.last_round)}` : '');
      $('tick-box').hidden = !(state.tick_seconds > 0 && state.status === 'playing');
      // A round paused while this page was closed or unreachable (the server stores that time apart).
      const away = state.pauses > 0 && state.status === 'playing';
      $('away-box').hidden = !away;
      if (away) {
        $('away-box').textContent = `This round paused while the page was away (${state.away_seconds.toFixed(1)} s in all); ` +
          'that time is not counted, and the round went on where it stopped.';
      }
    } else {
      renderWatchPanel();
      $('tick-box').hidden = true;
    }
    updateCountdown();
  }

  // Tick mode: the server's next_tick_seconds (not in docs/human-demos.md, used where given),
  // counted down from when that state arrived; else the tick period counted from when this
  // step was first seen.
  function updateCountdown() {
    if (!state || !(state.tick_seconds > 0) || state.status !== 'playing') return;
    const now = performance.now();
    const left = typeof state.next_tick_seconds === 'number'
      ? state.next_tick_seconds - (now - stateAt) / 1000
      : state.tick_seconds - (now - tickBase.at) / 1000;
    $('tick-countdown').textContent = `${Math.max(0, left).toFixed(1)} s`;
  }
  setInterval(updateCountdown, 100);

  poll();
})();
