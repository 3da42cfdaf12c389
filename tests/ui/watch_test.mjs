// Real-browser test of the `mixture watch` page (docs/human-demos.md, "Watch mode"): headless
// Debian chromium driven by puppeteer-core against the real server.
//
//   node tests/ui/watch_test.mjs [MIXTURE_BIN] [OUT_DIR]
//
// MIXTURE_BIN (or argv[2]) is the mixture binary, OUT_DIR (or argv[3], default build/ui_browser_out/watch)
// receives the demo files, the tiny training run, server logs and PNG screenshots. Every process
// started here inherits the caller's environment (CYCLONEDDS_URI included).
// Optional environment: SCENARIOS (comma list of a,b,c; default all), CHROMIUM (default
// /usr/bin/chromium), MIXTURE_UI_ASSETS (a directory such as ui/assets: the browser loads the
// page from there through a local proxy that forwards /api/ to the server, to try an edited page
// without rebuilding the binary).
//
// a) fc_easy heuristic demos replayed paused: the page's step button pressed through whole
//    episodes; after every press each robot and fire drawn (window.mixtureView.cells, their
//    pixel centres, the canvas pixels themselves) is where the server's state says and where the
//    demo file's own observations say (positions and vision windows decoded from
//    `demos export --obs`); step / episode counters, results, play / pause / speed buttons.
// b) pp_easy the same, briefly.
// c) a bc_dc checkpoint (attention communication): attention lines and message strips drawn
//    from the state's matrices, attention rows summing to 1, episodes advancing to the end.
//
// Prints one line per check; exits non-zero at the first failure. Servers started here are
// stopped on every exit path.
import fs from 'node:fs';
import path from 'node:path';
import {fileURLToPath} from 'node:url';
import {
  ASSETS, check, exportJson, fail, hasExited, installCleanup, launchBrowser, ok, openTab, pageState, runMain, runOk,
  saveScreenshot, setBin, signalServer, sleep, spawnServer, view, waitForState, waitForView,
} from './browser_util.mjs';

const HERE = path.dirname(fileURLToPath(import.meta.url));
const BIN = process.argv[2] || process.env.MIXTURE_BIN;
const OUT = path.resolve(process.argv[3] || process.env.MIXTURE_UI_OUT || path.join(HERE, '..', '..', 'build', 'ui_browser_out', 'watch'));
const SCENARIOS = (process.env.SCENARIOS || 'a,b,c').split(',').map((s) => s.trim());
// The page's class colours (ui/assets/app.js CLASS_STYLE): the canvas pixel inside each drawn
// robot must be its class's colour.
const CLASS_RGB = {
  predator: [0x1f, 0x6f, 0xd1], capture: [0x7b, 0x3f, 0xb3],
  perception: [0x23, 0x98, 0x4a], action: [0x0b, 0x72, 0x85],
};
// Vision channels after the per-class agent channels (core/env_spec.cc): the entity channel
// (prey for pp/pcp, burning cells for fc/sfc), then "outside the map".
const MOVES = [[0, -1], [1, 0], [0, 1], [-1, 0]];
// The page's speed slider positions (ui/assets/app.js SPEEDS).
const SPEEDS = [0.1, 0.25, 0.5, 1, 2, 4, 8, 16, 32, 50];

installCleanup();
setBin(BIN);

// ------------------------------------------------------------------ processes

// Starts `mixture watch <args> --port 0`; resolves {url, serverUrl, proc, logPath} once the URL is printed.
const startServer = (args, logName) => spawnServer(['watch', ...args, '--port', '0'], path.join(OUT, `${logName}.log`));

// Ctrl-C: the server must stop cleanly (exit 0) within 10 s.
async function stopServer(srv, what) {
  if (hasExited(srv)) fail(`${what}: the server had already exited`);
  const r = await signalServer(srv, 'SIGINT', 10000);
  if (r === null) { srv.proc.kill('SIGKILL'); await srv.proc.exited; fail(`${what}: server ignored SIGINT (log ${srv.logPath})`); }
  check(r.code === 0, `${what}: server stops on SIGINT with exit 0`, r);
}

// ------------------------------------------------------------------ page helpers

async function openPage(url) {
  const page = await openTab(url, {width: 1000, height: 700});
  await waitForView(page);
  return page;
}

function noPageErrors(page, what) {
  check(page.pageErrors.length === 0, `${what}: no script errors on the page`, page.pageErrors.join(' | '));
}

const text = (page, sel) => page.$eval(sel, (el) => el.textContent);

const waitState = (page, fn, arg, what, timeout = 15000) => waitForState(page, fn, arg, what, {timeout, polling: 10,
  summary: (s) => ({status: s.status, episode: s.episode, step: s.step, version: s.version, playing: s.playing,
    speed: s.speed, error: s.error})});

async function shot(page, name) {
  const p = path.join(OUT, `${name}.png`);
  await saveScreenshot(page, p, {shown: p});
}

// Clicks a button of the page (it must be enabled).
async function clickButton(page, id) {
  const disabled = await page.$eval(`#${id}`, (b) => b.disabled || b.hidden);
  if (disabled) fail(`#${id} is disabled or hidden when it should be pressable`);
  await page.click(`#${id}`);
}

// Presses the step button and waits for the next frame; returns the new state.
async function pressStep(page) {
  const before = await pageState(page);
  await clickButton(page, 'step-btn');
  return waitState(page, (st, v) => st.version > v, before.version, `a new frame after step (version ${before.version})`);
}

// What the canvas shows against the state: every robot of the state drawn once at its cell, the
// pixel centre where the page's layout puts it (alone: the cell's centre; several: a sub-grid),
// the canvas pixel there of its class colour; every fire / prey drawn at its cell.
// Returns a list of problems (empty = fine).
async function drawingProblems(page) {
  const got = await page.evaluate(() => {
    const v = window.mixtureView;
    const c = document.getElementById('grid');
    const g = c.getContext('2d');
    const px = (x, y) => Array.from(g.getImageData(Math.round(x), Math.round(y), 1, 1).data);
    // sample each robot inside its shape, off the index label: (-0.6 r, +0.3 r) from the centre
    const samples = v.cells.map((k) => ({k, centre: px(k.px, k.py)}));
    return {state: v.state, cells: v.cells, width: c.width, height: c.height, samples,
      status: document.getElementById('status').textContent,
      info: document.getElementById('watch-info').textContent,
      pixel: (() => {
        const out = {};
        for (const k of v.cells) {
          if (k.kind !== 'robot') continue;
          const n = Math.max(1, v.state.map_size | 0);
          const cell = Math.floor(500 / n);
          const group = v.cells.filter((o) => o.kind === 'robot' && o.x === k.x && o.y === k.y).length;
          const m = Math.ceil(Math.sqrt(group));
          const r = (cell / m) * (m === 1 ? 0.3 : 0.34);
          out[k.id] = px(k.px - 0.6 * r, k.py + 0.3 * r);
        }
        return out;
      })()};
  });
  const s = got.state;
  const bad = [];
  const n = s.map_size;
  const cell = Math.floor(500 / n);
  if (got.width !== cell * n || got.height !== cell * n) bad.push(`canvas ${got.width}x${got.height}, want ${cell * n} square`);
  const robotCells = got.cells.filter((c) => c.kind === 'robot');
  if (robotCells.length !== s.robots.length) bad.push(`${robotCells.length} robots drawn, the state has ${s.robots.length}`);
  const byCell = new Map();
  for (const r of s.robots) {
    const k = `${r.x},${r.y}`;
    if (!byCell.has(k)) byCell.set(k, []);
    byCell.get(k).push(r.index);
  }
  for (const r of s.robots) {
    const c = robotCells.filter((k) => k.id === r.index);
    if (c.length !== 1) { bad.push(`robot ${r.index} drawn ${c.length} times`); continue; }
    const d = c[0];
    if (d.x !== r.x || d.y !== r.y) bad.push(`robot ${r.index} drawn at (${d.x},${d.y}), state (${r.x},${r.y})`);
    const group = byCell.get(`${r.x},${r.y}`);
    const m = Math.ceil(Math.sqrt(group.length));
    const k = group.indexOf(r.index);
    const sub = cell / m;
    const wx = r.x * cell + ((k % m) + 0.5) * sub;
    const wy = r.y * cell + (Math.floor(k / m) + 0.5) * sub;
    if (Math.abs(d.px - wx) > 1e-6 || Math.abs(d.py - wy) > 1e-6) {
      bad.push(`robot ${r.index} centre (${d.px},${d.py}), want (${wx},${wy}) for cell (${r.x},${r.y}) of ${cell} px`);
    }
    const want = CLASS_RGB[r.class];
    const p = got.pixel[r.index];
    if (want && p && want.some((v, i) => Math.abs(v - p[i]) > 12)) {
      bad.push(`robot ${r.index} (${r.class}): canvas pixel rgb(${p.slice(0, 3)}) is not its class colour rgb(${want})`);
    }
  }
  for (const [kind, list] of [['fire', s.fires || []], ['prey', s.prey || []]]) {
    const drawn = got.cells.filter((c) => c.kind === kind);
    if (drawn.length !== list.length) bad.push(`${drawn.length} ${kind} drawn, the state has ${list.length}`);
    for (const f of list) {
      const d = drawn.find((c) => c.x === f.x && c.y === f.y);
      if (!d) { bad.push(`${kind} at (${f.x},${f.y}) not drawn`); continue; }
      if (Math.abs(d.px - (f.x + 0.5) * cell) > 1e-6 || Math.abs(d.py - (f.y + 0.5) * cell) > 1e-6) {
        bad.push(`${kind} at (${f.x},${f.y}) drawn with centre (${d.px},${d.py})`);
      }
      if (byCell.has(`${f.x},${f.y}`)) continue;       // a robot drawn over it
      const sample = got.samples.find((q) => q.k === d || (q.k.kind === kind && q.k.x === f.x && q.k.y === f.y));
      const [R, G, B] = sample.centre;
      // fire: yellow-orange-red gradient; prey: gold star (#f2b600)
      if (!(R > 200 && B < 130 && G < 235)) bad.push(`${kind} at (${f.x},${f.y}): canvas centre pixel rgb(${R},${G},${B})`);
    }
  }
  return {bad, state: s, texts: {status: got.status, info: got.info}};
}

// Decodes the env's observation (the demo file's obs row of one step) into positions and, for
// seeing robots, their vision windows; compares with the state. Returns problems.
function obsProblems(s, row) {
  const bad = [];
  const n = s.robots.length;
  const m = s.map_size;
  const nBlind = s.robots.filter((r) => r.blind).length;
  const seeingSize = n > nBlind ? (row.length - 2 * nBlind) / (n - nBlind) : 0;
  const w = 2 * s.vision + 1;
  const channels = (seeingSize - 2) / (w * w);
  const classes = [...new Set(s.robots.map((r) => r.class))];
  if (n > nBlind && (!Number.isInteger(channels) || channels !== classes.length + 2)) {
    return [`obs row of ${row.length} floats does not split into ${n} robots (${nBlind} blind) with ` +
      `${classes.length + 2} channels of ${w}x${w}`];
  }
  const entities = new Set([...(s.fires || []), ...(s.prey || [])].map((c) => `${c.x},${c.y}`));
  let off = 0;
  for (const r of s.robots) {
    const px = row[off];
    const py = row[off + 1];
    const cx = Math.round((px + 1) * (m - 1) / 2);
    const cy = Math.round((py + 1) * (m - 1) / 2);
    if (Math.abs(px - (2 * cx / (m - 1) - 1)) > 1e-6 || Math.abs(py - (2 * cy / (m - 1) - 1)) > 1e-6) {
      bad.push(`robot ${r.index}: obs position (${px},${py}) is not on the grid`);
    }
    if (cx !== r.x || cy !== r.y) bad.push(`robot ${r.index}: the env's obs says (${cx},${cy}), the state (${r.x},${r.y})`);
    off += 2;
    if (r.blind) continue;
    for (let c = 0; c < channels; c++) {
      for (let wy = 0; wy < w; wy++) {
        for (let wx = 0; wx < w; wx++) {
          const v = row[off + c * w * w + wy * w + wx];
          const x = r.x - s.vision + wx;
          const y = r.y - s.vision + wy;
          const outside = x < 0 || y < 0 || x >= m || y >= m;
          let want;
          if (c === channels - 1) want = outside;
          else if (outside) want = false;
          else if (c < classes.length) want = s.robots.some((o) => o.class === classes[c] && o.x === x && o.y === y);
          else want = entities.has(`${x},${y}`);
          if ((v !== 0) !== want) {
            const what = c === channels - 1 ? 'outside' : c < classes.length ? classes[c] : (s.domain.startsWith('p') ? 'prey' : 'fire');
            bad.push(`robot ${r.index}: its vision of (${x},${y}) channel ${what} is ${v} in the env's obs, the state says ${want}`);
          }
        }
      }
      if (bad.length > 4) return bad;
    }
    off += channels * w * w;
  }
  if (off !== row.length) bad.push(`obs row has ${row.length} floats, decoded ${off}`);
  return bad;
}

// The #status line and the watch panel name the episode and the step (texts read together
// with the state, drawingProblems).
function countersProblems(s, {status, info}) {
  const ep = `episode ${s.episode + 1}${s.episodes_total > 0 ? ` of ${s.episodes_total}` : ''}`;
  const st = `step ${s.step} / ${s.max_steps}`;
  const bad = [];
  if (!status.includes(ep) || !status.includes(st)) bad.push(`#status "${status}" lacks "${ep}" / "${st}"`);
  if (!info.includes(ep) || !info.includes(st)) bad.push(`#watch-info "${info}" lacks "${ep}" / "${st}"`);
  return bad;
}

// ------------------------------------------------------------------ demo replay (a, b)

async function scenarioDemos(tag, preset, {steps, stepEpisodes}) {
  const dir = path.join(OUT, `${tag}_${preset}`);
  fs.mkdirSync(dir, {recursive: true});
  const demo = path.join(dir, 'h.demo');
  await runOk(['demos', 'generate', '--env', preset, '--steps', String(steps), '--seed', '3', '--out', demo], 'demos generate');
  const d = await exportJson(demo, ['--obs']);
  const eps = d.episodes || [];
  check(eps.length >= stepEpisodes + 1 && eps.every((e) => Array.isArray(e.obs) && e.obs.length === e.length),
    `[${tag}] demos export --obs: ${eps.length} episodes, an obs row per step`, eps.map((e) => [e.length, e.obs && e.obs.length]));

  const srv = await startServer(['--demos', demo, '--paused'], `${tag}_${preset}_server`);
  ok(`[${tag}] watch server at ${srv.serverUrl}`);
  const page = await openPage(srv.url);
  let s = await pageState(page);
  check(s.mode === 'watch' && s.source === 'demos' && s.preset === preset && s.playing === false &&
    s.episode === 0 && s.step === 0 && s.episodes_total === eps.length && s.rounds_total === eps.length,
  `[${tag}] initial state: watch, demos, paused, episode 0 step 0 of ${eps.length} episodes`,
  {mode: s.mode, source: s.source, playing: s.playing, episode: s.episode, step: s.step, total: s.episodes_total});
  const panels = await page.evaluate(() => ({
    watch: !document.getElementById('watch-panel').hidden, record: !document.getElementById('record-panel').hidden,
    play: document.getElementById('play-btn').disabled, pause: document.getElementById('pause-btn').disabled,
    step: document.getElementById('step-btn').disabled}));
  check(panels.watch && !panels.record && !panels.play && panels.pause && !panels.step,
    `[${tag}] paused: watch panel shown, play and step enabled, pause disabled`, panels);

  // One frame against the state, the canvas and the demo file's observation of that step.
  let frames = 0;
  const checkFrame = async (what) => {
    const {bad, state, texts} = await drawingProblems(page);
    const e = eps[state.episode];
    if (state.step < e.length) bad.push(...obsProblems(state, e.obs[state.step]));
    bad.push(...countersProblems(state, texts));
    if (state.error) bad.push(`server error line: ${state.error}`);
    if (bad.length) fail(`[${tag}] ${what} (episode ${state.episode} step ${state.step}): ${bad.slice(0, 6).join('; ')}`);
    frames++;
    return state;
  };
  s = await checkFrame('start');
  ok(`[${tag}] episode 0 step 0: robots${preset.startsWith('fc') ? ' and fires' : ' and prey'} drawn where the state and the env's obs say`);
  await shot(page, `${tag}_${preset}_paused`);

  // Step through the first episodes by the step button.
  let pressed = 0;
  const t0 = Date.now();
  for (let k = 0; k < stepEpisodes; k++) {
    const e = eps[k];
    for (let t = 0; t < e.length; t++) {
      const prev = s;
      s = await pressStep(page);
      pressed++;
      if (s.episode !== k || s.step !== t + 1) fail(`[${tag}] after a step from episode ${k} step ${t}: episode ${s.episode} step ${s.step}`);
      // the state's actions are the recorded ones, and each robot moved by at most that action
      if (JSON.stringify(s.robots.map((r) => r.action)) !== JSON.stringify(e.actions[t])) {
        fail(`[${tag}] episode ${k} step ${t}: state actions ${JSON.stringify(s.robots.map((r) => r.action))}, recorded ${JSON.stringify(e.actions[t])}`);
      }
      for (const r of s.robots) {
        const a = e.actions[t][r.index];
        const p = prev.robots[r.index];
        const moved = [r.x - p.x, r.y - p.y];
        if (!(moved[0] === 0 && moved[1] === 0) && !(a < 4 && moved[0] === MOVES[a][0] && moved[1] === MOVES[a][1])) {
          fail(`[${tag}] episode ${k} step ${t}: robot ${r.index} moved by ${moved} on action ${a}`);
        }
      }
      await checkFrame(`after step ${t + 1}`);
      if (k === 0 && t === Math.floor(e.length / 2)) await shot(page, `${tag}_${preset}_mid_episode`);
    }
    // the episode's last frame: its result listed, the next press begins episode k + 1
    const lr = s.last_round;
    if (!lr || lr.round !== k || lr.steps !== e.length || lr.won !== e.won) {
      fail(`[${tag}] episode ${k} over: last_round ${JSON.stringify(lr)}, recorded length ${e.length} won ${e.won}`);
    }
    const info = await text(page, '#watch-info');
    if (!info.includes(`last episode ${k + 1}: ${e.won ? 'won' : 'not won'} in ${e.length} steps`)) {
      fail(`[${tag}] #watch-info does not show episode ${k + 1}'s result: "${info}"`);
    }
    const want = (eps.slice(0, k + 1).reduce((a, x) => a + (x.won ? x.length : s.max_steps), 0)) / (k + 1);
    if (Math.abs(s.steps_to_win_so_far - want) > 1e-9) fail(`[${tag}] steps_to_win_so_far ${s.steps_to_win_so_far}, want ${want}`);
    s = await pressStep(page);
    pressed++;
    if (s.episode !== k + 1 || s.step !== 0) fail(`[${tag}] the step after episode ${k}'s end shows episode ${s.episode} step ${s.step}`);
    await checkFrame(`episode ${k + 1} start`);
  }
  const secs = (Date.now() - t0) / 1000;
  ok(`[${tag}] ${pressed} presses of the step button through ${stepEpisodes} episodes (${secs.toFixed(1)} s): every frame ` +
    'drawn where the state says and where the env\'s observations say; step and episode counters advance; results listed');
  check(s.playing === false, `[${tag}] still paused after stepping`, s.playing);

  // play / pause / speed from the page's controls
  await clickButton(page, 'play-btn');
  s = await waitState(page, (st) => st.playing === true, null, 'playing after the play button');
  const playFrom = {episode: s.episode, step: s.step};
  s = await waitState(page, (st, f) => st.episode !== f.episode || st.step >= f.step + 1, playFrom,
    'a step on its own while playing (speed 1: every 0.5 s)', 3000);
  let dis = await page.evaluate(() => ['play-btn', 'pause-btn', 'step-btn'].map((id) => document.getElementById(id).disabled));
  check(JSON.stringify(dis) === '[true,false,true]', `[${tag}] play button: state.playing true, steps advance, only pause pressable`, dis);
  await checkFrame('while playing');
  await clickButton(page, 'pause-btn');
  s = await waitState(page, (st) => st.playing === false, null, 'paused after the pause button');
  const pausedAt = {episode: s.episode, step: s.step, version: s.version};
  await sleep(800);
  s = await pageState(page);
  check(s.episode === pausedAt.episode && s.step === pausedAt.step, `[${tag}] pause button: state.playing false, no step in 0.8 s`,
    {before: pausedAt, after: {episode: s.episode, step: s.step}});
  // the speed slider: one key step right (1 -> 2), then a click at its right end (50)
  check(s.speed === 1 && Math.abs(s.tick_seconds - 0.5) < 1e-9, `[${tag}] speed 1 (0.5 s a step) to begin with`, {speed: s.speed, tick: s.tick_seconds});
  await page.focus('#speed');
  await page.keyboard.press('ArrowRight');
  s = await waitState(page, (st) => st.speed === 2, null, 'state.speed 2 after ArrowRight on the speed slider');
  check(Math.abs(s.tick_seconds - 0.25) < 1e-9 && (await text(page, '#speed-value')) === '2',
    `[${tag}] speed slider: state.speed 2, 0.25 s a step, the label says 2`, {tick: s.tick_seconds});
  await checkFrame('after the speed change');
  const box = await (await page.$('#speed')).boundingBox();
  await page.mouse.click(box.x + box.width - 2, box.y + box.height / 2);
  s = await waitState(page, (st) => st.speed === 50, null, 'state.speed 50 after clicking the slider\'s right end');
  ok(`[${tag}] speed slider at its right end: state.speed ${s.speed}`);
  await clickButton(page, 'play-btn');
  // let it play to the end, checking whatever frames the page shows on the way
  const tPlay = Date.now();
  let seen = 0;
  while (true) {
    s = await pageState(page);
    if (s.status === 'finished') break;
    if (Date.now() - tPlay > 30000) fail(`[${tag}] not finished 30 s after playing at speed 50 (episode ${s.episode} step ${s.step})`);
    await checkFrame('while playing at speed 50');
    seen++;
    await sleep(40);
  }
  ok(`[${tag}] played to the end at speed 50 in ${((Date.now() - tPlay) / 1000).toFixed(1)} s; ${seen} frames on the way checked`);
  s = await waitState(page, (st) => st.status === 'finished' && st.playing === false, null, 'finished and stopped');
  s = await checkFrame('finished');
  const last = eps[eps.length - 1];
  check(s.episode === eps.length - 1 && s.step === last.length && s.rounds.length === Math.min(eps.length, 100),
    `[${tag}] finished on the last episode's last frame, every episode listed`,
    {episode: s.episode, step: s.step, rounds: s.rounds.length, want: [eps.length - 1, last.length]});
  const mismatched = s.rounds.filter((r) => r.steps !== eps[r.round].length || r.won !== eps[r.round].won);
  check(mismatched.length === 0, `[${tag}] every episode's result (won, steps) is the recording's`, mismatched);
  const all = eps.reduce((a, x) => a + (x.won ? x.length : s.max_steps), 0) / eps.length;
  check(Math.abs(s.steps_to_win_so_far - all) < 1e-9, `[${tag}] steps_to_win_so_far = mean over the file (${all.toFixed(3)})`,
    s.steps_to_win_so_far);
  dis = await page.evaluate(() => ['play-btn', 'pause-btn', 'step-btn'].map((id) => document.getElementById(id).disabled));
  const status = await text(page, '#status');
  check(JSON.stringify(dis) === '[true,true,true]' && /finished/.test(status),
    `[${tag}] finished: play, pause and step disabled, the status says finished`, {dis, status});
  const r409 = await page.evaluate(async () => {
    const res = await fetch('api/control', {method: 'POST', headers: {'Content-Type': 'application/json'},
      body: '{"command": "step"}'});
    return {status: res.status, body: await res.json()};
  });
  check(r409.status === 409 && typeof r409.body.error === 'string', `[${tag}] step after the end: 409`, r409);
  await shot(page, `${tag}_${preset}_finished`);
  ok(`[${tag}] ${frames} frames checked in all`);
  noPageErrors(page, `[${tag}]`);
  await page.close();
  await stopServer(srv, `[${tag}]`);
}

// ------------------------------------------------------------------ checkpoint (c)

async function scenarioCheckpoint() {
  const dir = path.join(OUT, 'c_checkpoint');
  fs.rmSync(dir, {recursive: true, force: true});
  fs.mkdirSync(dir, {recursive: true});
  const runDir = path.join(dir, 'RUN');
  const t0 = Date.now();
  await runOk(['train', '--inprocess', '--preset', 'pp_easy', '--method', 'bc_dc', '--iterations', '2', '--out', runDir, '--quiet'],
    'train bc_dc');
  check(fs.existsSync(path.join(runDir, 'best')), `[c] trained a tiny bc_dc policy in ${((Date.now() - t0) / 1000).toFixed(1)} s`);

  const srv = await startServer(['--checkpoint', path.join(runDir, 'best'), '--episodes', '2'], 'c_checkpoint_server');
  ok(`[c] watch server at ${srv.serverUrl}`);
  const page = await openPage(srv.url);
  let s = await pageState(page);
  check(s.mode === 'watch' && s.source === 'checkpoint' && s.method === 'bc_dc' && s.comm === 'attention' &&
    s.episodes_total === 2 && s.playing === true,
  '[c] state: watch, checkpoint, bc_dc, attention comm, 2 episodes, playing',
  {source: s.source, method: s.method, comm: s.comm, total: s.episodes_total, playing: s.playing});

  // frames while playing: robots where the state says, attention and message strips as drawn
  let checked = 0;
  let withLines = 0;
  const episodes = new Set();
  let lastKey = '';
  const tPlay = Date.now();
  while (true) {
    const got = await page.evaluate(() => {
      const v = window.mixtureView;
      const g = document.getElementById('grid').getContext('2d');
      const mid = (v.attentionLines || []).map((l) => Array.from(g.getImageData(Math.round((l.x1 + l.x2) / 2),
        Math.round((l.y1 + l.y2) / 2), 1, 1).data));
      const strips = Array.from(document.querySelectorAll('#heat-strips .strip canvas')).map((c) => {
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let painted = 0;
        for (let k = 3; k < d.length; k += 4) if (d[k] > 0) painted++;
        return {w: c.width, painted};
      });
      return {state: v.state, lines: v.attentionLines, mid, strips,
        heatShown: !document.getElementById('heat-box').hidden};
    });
    s = got.state;
    const key = `${s.episode}:${s.step}`;
    if (key !== lastKey) {
      lastKey = key;
      episodes.add(s.episode);
      const {bad} = await drawingProblems(page);
      const now = await pageState(page);
      if (now.version === s.version) {
        const n = s.robots.length;
        if (s.error) bad.push(`server error line: ${s.error}`);
        if (s.step > 0) {
          const A = s.attention;
          if (!Array.isArray(A) || A.length !== n || A.some((row) => !Array.isArray(row) || row.length !== n)) {
            bad.push(`attention is not ${n}x${n}: ${JSON.stringify(A)}`);
          } else {
            A.forEach((row, i) => {
              const sum = row.reduce((a, b) => a + b, 0);
              if (Math.abs(sum - 1) > 1e-4 || row.some((w) => !(w >= 0 && w <= 1))) bad.push(`attention row ${i} sums to ${sum}: ${row}`);
            });
            // the lines drawn: one per (receiver, sender != receiver) with weight > 0.02, from
            // the sender's drawn centre to the receiver's (offset 3 px sideways)
            const want = [];
            A.forEach((row, recv) => row.forEach((w, send) => { if (recv !== send && w > 0.02) want.push(`${send}>${recv}`); }));
            const drew = (got.lines || []).map((l) => `${l.from}>${l.to}`);
            if (want.sort().join() !== drew.slice().sort().join()) bad.push(`attention lines drawn ${drew}, want ${want}`);
            const cells = (await view(page)).cells.filter((c) => c.kind === 'robot');
            for (const l of got.lines || []) {
              const a = cells.find((c) => c.id === l.from);
              const b = cells.find((c) => c.id === l.to);
              if (Math.abs(l.weight - A[l.to][l.from]) > 1e-9) bad.push(`line ${l.from}>${l.to} weight ${l.weight}, attention ${A[l.to][l.from]}`);
              if (Math.hypot(l.x1 - a.px, l.y1 - a.py) > 3.01 || Math.hypot(l.x2 - b.px, l.y2 - b.py) > 3.01) {
                bad.push(`line ${l.from}>${l.to} does not join the robots' centres`);
              }
            }
            // the canvas shows the lines: a magenta-ish pixel at a line's midpoint (counted over
            // the frames: a midpoint may lie under a prey star or a robot)
            if (got.mid.some(([R, G, B]) => R > 150 && G < R - 25 && G < B - 15)) withLines++;
          }
          const mv = s.message_vectors;
          if (!Array.isArray(mv) || mv.length !== n) bad.push(`message_vectors has ${mv && mv.length} rows, want ${n}`);
          else if (!got.heatShown || got.strips.length !== n || got.strips.some((x, i) => x.w < mv[i].length || x.painted === 0)) {
            bad.push(`message strips: shown ${got.heatShown}, ${JSON.stringify(got.strips)} for ${n} rows of ${mv[0].length}`);
          }
        }
        if (bad.length) fail(`[c] episode ${s.episode} step ${s.step}: ${bad.slice(0, 6).join('; ')}`);
        checked++;
        if (s.step === 3 && s.episode === 0) await shot(page, 'c_checkpoint_attention');
        if (checked === 4) {
          // faster, from the slider: a key step right twice (1 -> 2 -> 4)
          for (let k = 0; k < 2; k++) {
            await page.focus('#speed');
            await page.keyboard.press('ArrowRight');
          }
          await waitState(page, (st) => st.speed === 4, null, 'speed 4 from the slider');
          ok('[c] speed slider: state.speed 4');
        }
      }
    }
    if (s.status === 'finished') break;
    if (Date.now() - tPlay > 40000) fail(`[c] not finished within 40 s (episode ${s.episode} step ${s.step})`);
    await sleep(20);
  }
  check(checked >= 6 && withLines >= 3, `[c] ${checked} frames: robots where the state says, attention ${s.robots.length}x${s.robots.length} ` +
    `rows summing to 1, its lines drawn (${withLines} frames with lines seen on the canvas), one message strip per robot`,
  {checked, withLines});
  check(episodes.has(0) && episodes.has(1) && s.episode === 1 && s.rounds.length === 2,
    '[c] episodes advanced 1 -> 2 and the session finished with both listed', {episodes: [...episodes], rounds: s.rounds});
  check(typeof s.steps_to_win_so_far === 'number' &&
    Math.abs(s.steps_to_win_so_far - s.rounds.reduce((a, r) => a + (r.won ? r.steps : s.max_steps), 0) / 2) < 1e-9,
  '[c] steps_to_win_so_far = mean of the two episodes', {so_far: s.steps_to_win_so_far, rounds: s.rounds});
  await shot(page, 'c_checkpoint_finished');
  noPageErrors(page, '[c]');
  await page.close();
  await stopServer(srv, '[c]');
}

// ------------------------------------------------------------------ main

async function main() {
  if (!BIN) fail('usage: node watch_test.mjs MIXTURE_BIN [OUT_DIR] (or env MIXTURE_BIN)');
  if (!fs.existsSync(BIN)) fail(`no mixture binary at ${BIN}`);
  fs.mkdirSync(OUT, {recursive: true});
  const t0 = Date.now();
  const browser = await launchBrowser('mixture-ui-chromium-');
  ok(`browser ${await browser.version()}`);
  if (ASSETS) ok(`the page comes from ${ASSETS} (MIXTURE_UI_ASSETS), the API from the server`);
  if (SCENARIOS.includes('a')) await scenarioDemos('a', 'fc_easy', {steps: 200, stepEpisodes: 3});
  if (SCENARIOS.includes('b')) await scenarioDemos('b', 'pp_easy', {steps: 60, stepEpisodes: 1});
  if (SCENARIOS.includes('c')) await scenarioCheckpoint();
  console.log(`PASS all watch page checks (${((Date.now() - t0) / 1000).toFixed(1)} s)`);
}

await runMain(main, {failureShot: path.join(OUT, 'failure.png')});
