// Real-browser test of the `mixture record` page: headless Debian chromium driven by
// puppeteer-core against the real server (docs/human-demos.md, "HTTP API").
//
//   node tests/ui/record_test.mjs [MIXTURE_BIN] [OUT_DIR]
//
// MIXTURE_BIN (or argv[2]) is the mixture binary, OUT_DIR (or argv[3], default
// tests/ui/out) receives demo files, server logs and PNG screenshots. Every process started
// here inherits the caller's environment (CYCLONEDDS_URI included).
// Optional environment: ROUNDS (rounds per preset in scenario a, default 20), SCENARIOS
// (comma list of a,b,c,d; default all), SEED (default 7), CHROMIUM (default /usr/bin/chromium),
// MIXTURE_UI_ASSETS (a directory such as ui/assets: the browser then loads the page from there
// through a local proxy that forwards /api/ to the server, to try an edited page without
// rebuilding the binary; the default tests the page compiled into the binary).
//
// Prints one line per check; exits non-zero at the first failure. Servers started here are
// stopped on every exit path.
import fs from 'node:fs';
import path from 'node:path';
import {fileURLToPath} from 'node:url';
import {
  ASSETS, check, exportJson, fail, installCleanup, launchBrowser, ok, openTab, pageState, run, runMain, runOk,
  saveScreenshot, setBin, sleep, spawnServer, stopServer, view, waitForState, waitForView,
} from './browser_util.mjs';

const HERE = path.dirname(fileURLToPath(import.meta.url));
const BIN = process.argv[2] || process.env.MIXTURE_BIN;
const OUT = path.resolve(process.argv[3] || process.env.MIXTURE_UI_OUT || path.join(HERE, 'out'));
const ROUNDS = Number(process.env.ROUNDS || 20);
const SEED = Number(process.env.SEED || 7);
const SCENARIOS = (process.env.SCENARIOS || 'a,b,c,d').split(',').map((s) => s.trim());
// max_steps of the presets used (only to size `demos generate --steps` so that it yields at
// least ROUNDS whole episodes; the server's state is checked against it too).
const MAX_STEPS = {pp_easy: 20, fc_easy: 80};
const ACTION_KEYS = [['ArrowUp', 'KeyW'], ['ArrowRight', 'KeyD'], ['ArrowDown', 'KeyS'],
  ['ArrowLeft', 'KeyA'], ['Space', 'Space'], ['KeyE', 'KeyX']];

installCleanup();
setBin(BIN);

// ------------------------------------------------------------------ processes

// Starts `mixture record <args> --port 0`; resolves {url, serverUrl, proc, logPath} once the URL is printed.
const startServer = (args, logName) => spawnServer(['record', ...args, '--port', '0'], path.join(OUT, `${logName}.log`));

// ------------------------------------------------------------------ page helpers

async function openPage(url) {
  const page = await openTab(url, {width: 1150, height: 860});
  ok('GET / answers 200');
  await waitForView(page);
  return page;
}

function noPageErrors(page) {
  if (page.pageErrors.length) fail(`page errors: ${page.pageErrors.join(' | ')}`);
}

const waitState = (page, fn, arg, what, timeout = 15000) => waitForState(page, fn, arg, what, {timeout, polling: 15,
  summary: (s) => ({status: s.status, round: s.round, step: s.step, version: s.version,
    actions: (s.robots || []).map((r) => r.action), error: undefined})});

const shot = (page, name) => saveScreenshot(page, path.join(OUT, `${name}.png`));

// The drawn items must match the state: every robot, prey and fire at its cell.
async function checkDrawing(page, what) {
  const v = await view(page);
  const s = v.state;
  const robots = v.cells.filter((c) => c.kind === 'robot');
  const bad = [];
  for (const r of s.robots) {
    const c = robots.find((k) => k.id === r.index);
    if (!c || c.x !== r.x || c.y !== r.y) bad.push(`robot ${r.index}`);
  }
  const cellPx = await page.$eval('#grid', (el, n) => el.width / n, s.map_size);
  for (const c of v.cells) {
    if (c.px < c.x * cellPx || c.px > (c.x + 1) * cellPx || c.py < c.y * cellPx || c.py > (c.y + 1) * cellPx) {
      bad.push(`${c.kind} ${c.id} drawn outside its cell`);
    }
  }
  const nPrey = v.cells.filter((c) => c.kind === 'prey').length;
  const nFire = v.cells.filter((c) => c.kind === 'fire').length;
  if (nPrey !== (s.prey || []).length) bad.push(`prey drawn ${nPrey} of ${(s.prey || []).length}`);
  if (nFire !== (s.fires || []).length) bad.push(`fires drawn ${nFire} of ${(s.fires || []).length}`);
  check(bad.length === 0, `${what}: the canvas shows every robot, prey and fire of the state`, bad.join(', '));
}

async function postFromPage(page, verb, rawBody) {
  return page.evaluate(async (verb, rawBody) => {
    const res = await fetch(`/api/${verb}`, {method: 'POST', headers: {'Content-Type': 'application/json'}, body: rawBody});
    const text = await res.text();
    let json = null;
    try { json = JSON.parse(text); } catch (_) { /* not JSON */ }
    return {status: res.status, text: text.slice(0, 300), json};
  }, verb, rawBody);
}

async function press(page, key) { await page.keyboard.press(key); }

// Plays one step: for each robot select it (number key) and press its action's key.
// keyStyle 0: arrows / space / E, 1: WASD / space / X.
async function playStepByKeys(page, actions, keyStyle) {
  for (let i = 0; i < actions.length; i++) {
    await press(page, `Digit${i + 1}`);
    await press(page, ACTION_KEYS[actions[i]][keyStyle]);
  }
}

// ------------------------------------------------------------------ scenario a

async function scenarioHeuristicReplay(preset) {
  const dir = path.join(OUT, `a_${preset}`);
  fs.mkdirSync(dir, {recursive: true});
  const heur = path.join(dir, 'heur.demo');
  const rec = path.join(dir, 'rec.demo');
  fs.rmSync(rec, {force: true});
  const steps = ROUNDS * MAX_STEPS[preset];
  await runOk(['demos', 'generate', '--env', preset, '--steps', String(steps), '--seed', String(SEED), '--out', heur],
    'demos generate');
  const h = await exportJson(heur, ['--json']);
  check(Array.isArray(h.episodes) && h.episodes.length >= ROUNDS,
    `[a ${preset}] heuristic file has >= ${ROUNDS} episodes`, h.episodes && h.episodes.length);
  const eps = h.episodes.slice(0, ROUNDS);
  for (const [k, e] of eps.entries()) {
    if (!Array.isArray(e.actions) || e.actions.length !== e.length) {
      fail(`[a ${preset}] heuristic episode ${k}: actions has ${e.actions && e.actions.length} steps, length ${e.length}`);
    }
  }

  const srv = await startServer(['--env', preset, '--episodes', String(ROUNDS), '--seed', String(SEED), '--out', rec],
    `a_${preset}_server`);
  ok(`[a ${preset}] record server at ${srv.url}`);
  const page = await openPage(srv.url);
  let s = await pageState(page);
  check(s.mode === 'record' && s.status === 'ready' && s.round === 0 && s.preset === preset,
    `[a ${preset}] initial state: record, ready, round 0`, {mode: s.mode, status: s.status, round: s.round, preset: s.preset});
  check(s.rounds_total === ROUNDS, `[a ${preset}] rounds_total = ${ROUNDS}`, s.rounds_total);
  check(s.max_steps === MAX_STEPS[preset], `[a ${preset}] max_steps = ${MAX_STEPS[preset]}`, s.max_steps);
  check(s.robots.length === eps[0].actions[0].length, `[a ${preset}] robot count matches the heuristic file`,
    `${s.robots.length} vs ${eps[0].actions[0].length}`);
  const startVisible = await page.$eval('#start-btn', (b) => !b.hidden);
  check(startVisible, `[a ${preset}] Start button shown while ready`);
  await checkDrawing(page, `[a ${preset}] start`);
  await shot(page, `a_${preset}_start`);

  const t0 = Date.now();
  for (let k = 0; k < ROUNDS; k++) {
    const ep = eps[k];
    const keyStyle = k % 2;
    s = await waitState(page, (st, k) => st.status === 'ready' && st.round === k, k, `round ${k} ready`);
    await press(page, 'Enter');
    s = await waitState(page, (st, k) => st.status === 'playing' && st.round === k, k, `round ${k} playing after Enter`);
    if (k === 0) {
      const st = await page.$eval('#status', (el) => el.textContent);
      check(/step 0/.test(st) && /round 1 of/.test(st), `[a ${preset}] #status shows round and step`, st);
    }
    for (let t = 0; t < ep.length; t++) {
      const acts = ep.actions[t];
      if (k === 0 && t === 0) {
        // selection: number keys select, an action moves the selection on to the next robot
        await press(page, 'Digit1');
        let v = await view(page);
        check(v.selected === 0, `[a ${preset}] key 1 selects robot 0`, v.selected);
        await press(page, ACTION_KEYS[acts[0]][0]);
        if (acts.length > 1) {
          v = await view(page);
          check(v.selected === 1, `[a ${preset}] after an action the next robot is selected`, v.selected);
          await page.waitForFunction(() => window.mixtureView.state.robots[0].action >= 0, {polling: 15, timeout: 5000})
            .catch(() => fail('robot 0 action never showed in the state'));
          const st = await page.$eval('#status', (el) => el.textContent);
          check(/actions chosen 1 of/.test(st), `[a ${preset}] #status counts the chosen actions`, st);
        }
        for (let i = 1; i < acts.length; i++) {
          await press(page, `Digit${i + 1}`);
          await press(page, ACTION_KEYS[acts[i]][0]);
        }
      } else {
        await playStepByKeys(page, acts, keyStyle);
      }
      s = await waitState(page, (st, a) => st.round !== a.k || st.step > a.t || st.status !== 'playing',
        {k, t}, `round ${k} step ${t} -> ${t + 1}`);
      const last = t === ep.length - 1;
      if (!last && s.status !== 'playing') {
        fail(`[a ${preset}] round ${k} ended after ${t + 1} steps (${s.status}); the heuristic episode has ${ep.length} ` +
          `(same seed ${SEED}, episode ${k}: the recording does not reproduce the heuristic's env)`);
      }
      if (!last && s.step !== t + 1) fail(`[a ${preset}] round ${k}: step ${s.step} after ${t + 1} team steps`);
      if (k === 0 && t === Math.floor(ep.length / 2)) {
        await checkDrawing(page, `[a ${preset}] mid-round`);
        await shot(page, `a_${preset}_mid_round`);
      }
    }
    s = await waitState(page, (st, k) => st.round === k && st.status === 'round_over', k,
      `round ${k} over after ${ep.length} steps (the heuristic episode's length)`, 5000);
    if (!s.last_round || s.last_round.steps !== ep.length) {
      fail(`[a ${preset}] round ${k}: last_round ${JSON.stringify(s.last_round)}, expected steps ${ep.length}`);
    }
    if (ep.won !== undefined && s.last_round.won !== ep.won) {
      fail(`[a ${preset}] round ${k}: won ${s.last_round.won}, heuristic episode won ${ep.won}`);
    }
    if (k === 0) {
      const res = await page.$eval('#result', (el) => (el.hidden ? '' : el.textContent));
      check(/steps/.test(res) && /score/.test(res), `[a ${preset}] round result shown`, res);
      const nextVisible = await page.$eval('#next-btn', (b) => !b.hidden);
      check(nextVisible, `[a ${preset}] Next button shown when the round is over`);
      await shot(page, `a_${preset}_round_end`);
    }
    await press(page, 'Enter');
  }
  s = await waitState(page, (st) => st.status === 'finished', null, 'status finished after the last round');
  ok(`[a ${preset}] played ${ROUNDS} rounds by keys in ${((Date.now() - t0) / 1000).toFixed(1)} s`);
  check(Array.isArray(s.rounds) && s.rounds.length === ROUNDS, `[a ${preset}] state.rounds lists ${ROUNDS} rounds`,
    s.rounds && s.rounds.length);
  const table = await page.$$eval('#round-table tbody tr', (rows) => rows.length);
  check(table === ROUNDS, `[a ${preset}] the page shows the round table`, table);
  await shot(page, `a_${preset}_finished`);
  noPageErrors(page);
  await page.close();
  await stopServer(srv);

  await runOk(['demos', 'validate', rec], `demos validate ${rec}`);
  ok(`[a ${preset}] demos validate rec.demo`);
  const r = await exportJson(rec, ['--json']);
  check(Array.isArray(r.episodes) && r.episodes.length >= ROUNDS, `[a ${preset}] rec.demo has ${ROUNDS} episodes`,
    r.episodes && r.episodes.length);
  for (let k = 0; k < ROUNDS; k++) {
    const a = r.episodes[k];
    const b = eps[k];
    if (a.length !== b.length) fail(`[a ${preset}] episode ${k}: recorded length ${a.length}, heuristic ${b.length}`);
    if (JSON.stringify(a.actions) !== JSON.stringify(b.actions)) {
      const t = a.actions.findIndex((row, i) => JSON.stringify(row) !== JSON.stringify(b.actions[i]));
      fail(`[a ${preset}] episode ${k} step ${t}: recorded ${JSON.stringify(a.actions[t])}, pressed ${JSON.stringify(b.actions[t])}`);
    }
  }
  ok(`[a ${preset}] export of rec.demo: the same actions and lengths as the heuristic's first ${ROUNDS} episodes`);
}

// ------------------------------------------------------------------ scenario b

async function scenarioComm() {
  const dir = path.join(OUT, 'b_comm');
  fs.mkdirSync(dir, {recursive: true});
  const rec = path.join(dir, 'comm.demo');
  fs.rmSync(rec, {force: true});
  const srv = await startServer(['--env', 'pp_easy', '--episodes', '1', '--seed', String(SEED), '--with-comm', '--out', rec],
    'b_comm_server');
  const page = await openPage(srv.url);
  let s = await pageState(page);
  check(s.with_comm === true && Array.isArray(s.comm_symbols) && s.comm_symbols.length === 26,
    '[b] with_comm state with 26 symbols', {with_comm: s.with_comm, n: s.comm_symbols && s.comm_symbols.length});
  const nButtons = await page.$$eval('#palette button', (b) => b.length);
  check(nButtons === 26, '[b] the palette has 26 buttons', nButtons);
  const labels = await page.$$eval('#palette button', (b) => b.map((x) => x.textContent).join(''));
  check(labels === s.comm_symbols.join(''), '[b] palette labelled with state.comm_symbols', labels);
  await page.click('#start-btn');
  s = await waitState(page, (st) => st.status === 'playing', null, 'playing after clicking Start');
  ok('[b] Start button starts the round');
  const n = s.robots.length;
  const sent = [];
  const sentActions = [];
  for (let t = 0; t < s.max_steps; t++) {
    const msgs = [];
    const acts = [];
    for (let i = 0; i < n; i++) {
      if (t === 0) {
        // select by clicking the robot on the canvas
        const v = await view(page);
        const c = v.cells.find((k) => k.kind === 'robot' && k.id === i);
        const box = await (await page.$('#grid')).boundingBox();
        await page.mouse.click(box.x + c.px, box.y + c.py);
        const sel = (await view(page)).selected;
        check(sel === i, `[b] clicking robot ${i} on the canvas selects it`, sel);
      } else {
        const sel = (await view(page)).selected;
        if (sel !== i) fail(`[b] step ${t}: robot ${i} should be selected after robot ${i - 1} got action and message, got ${sel}`);
      }
      const m = (t * 5 + i * 7 + 3) % 26;
      msgs.push(m);
      await page.click(`#palette button[data-message="${m}"]`);
      const sel = (await view(page)).selected;
      if (sel !== i) fail(`[b] the selection moved away from robot ${i} after only its message`);
      const a = (t + i) % 5;       // any moves: the round ends at max_steps at the latest
      acts.push(a);
      await press(page, ACTION_KEYS[a][t % 2]);
    }
    sent.push(msgs);
    sentActions.push(acts);
    s = await waitState(page, (st, t) => st.step > t || st.status !== 'playing', t, `comm step ${t} -> ${t + 1}`);
    if (s.status !== 'playing') break;
    if (t === 0) {
      const last = s.robots.map((r) => r.last_message);
      check(JSON.stringify(last) === JSON.stringify(msgs), '[b] state last_message = the messages clicked', {last, msgs});
      const shown = await page.$$eval('#robot-list .msg', (els) => els.map((e) => e.textContent));
      const want = msgs.map((m) => s.comm_symbols[m]);
      check(shown.length === n && shown.every((txt, i) => txt.includes(`last ${want[i]}`)),
        '[b] the page shows each robot\'s last message', shown);
      await shot(page, 'b_comm_playing');
    }
  }
  check(s.status === 'round_over' || s.status === 'finished', '[b] the comm round ended', s.status);
  noPageErrors(page);
  await page.close();
  await stopServer(srv);
  const r = await exportJson(rec, ['--json']);
  const ep = r.episodes && r.episodes[0];
  check(ep && ep.length === sent.length, '[b] export has the comm round with its length', ep && ep.length);
  check(JSON.stringify(ep.actions) === JSON.stringify(sentActions), '[b] export shows the actions pressed');
  if (!('messages' in ep)) fail(`[b] export's episode has no "messages" (keys: ${Object.keys(ep).join(', ')})`);
  check(JSON.stringify(ep.messages) === JSON.stringify(sent), '[b] export shows the messages clicked',
    {exported: ep.messages, clicked: sent});
  await runOk(['demos', 'validate', rec], 'demos validate comm.demo');
  ok('[b] demos validate comm.demo');
}

// ------------------------------------------------------------------ scenario c

async function scenarioTick() {
  const dir = path.join(OUT, 'c_tick');
  fs.mkdirSync(dir, {recursive: true});
  const rec = path.join(dir, 'tick.demo');
  fs.rmSync(rec, {force: true});
  const srv = await startServer(['--env', 'pp_easy', '--episodes', '1', '--seed', String(SEED), '--tick-seconds', '0.3', '--out', rec],
    'c_tick_server');
  const page = await openPage(srv.url);
  let s = await pageState(page);
  check(Math.abs(s.tick_seconds - 0.3) < 1e-9, '[c] tick_seconds = 0.3', s.tick_seconds);
  await sleep(700);
  s = await pageState(page);
  check(s.status === 'ready' && s.step === 0, '[c] no tick before Start', {status: s.status, step: s.step});
  await press(page, 'Enter');
  const t0 = Date.now();
  s = await waitState(page, (st) => st.status === 'playing', null, 'playing after Enter');
  const countdown = await page.$eval('#tick-box', (el) => (el.hidden ? '' : el.textContent));
  check(/\d+\.\d s/.test(countdown), '[c] the page shows a countdown to the next tick', countdown);
  s = await waitState(page, (st) => st.step >= 3 || st.status !== 'playing', null, 'three ticks without input', 5000);
  const secs = (Date.now() - t0) / 1000;
  check(s.step >= 3 || s.status !== 'playing', `[c] step advanced to ${s.step} in ${secs.toFixed(2)} s without input`);
  check(secs > 0.5, '[c] ticks are not faster than 0.3 s', secs);
  await shot(page, 'c_tick');
  noPageErrors(page);
  // Issue 32 §1: the tab is closed mid-round for 3 s (ten ticks). The round pauses instead of
  // recording ten steps of "stay", and goes on where it stopped once a tab is open again.
  const left = (await pageState(page)).step;
  await page.close();
  await sleep(3000);
  const again = await openPage(srv.url);
  s = await pageState(again);
  check(s.status === 'playing' && s.step - left <= 3, `[c] away for 3 s at a 0.3 s tick: step ${left} -> ${s.step}, the round paused`,
    {left, step: s.step, status: s.status});
  check(s.away_seconds >= 2.5 && s.pauses === 1, `[c] the page says the round was paused ${s.away_seconds.toFixed(1)} s`,
    {away: s.away_seconds, pauses: s.pauses});
  const notice = await again.$eval('#away-box', (el) => (el.hidden ? '' : el.textContent));
  check(/paused while the page was away/.test(notice), '[c] the page tells the demonstrator the round paused', notice);
  s = await waitState(again, (st) => st.status !== 'playing', null, 'the round ends at the cap', 20000);
  const e = (await exportJson(rec)).episodes[0];
  const away = e.away_seconds.reduce((a, b) => a + b, 0);
  check(away >= 2.5, `[c] the file stores ${away.toFixed(2)} s away, apart from the steps`, e.away_seconds);
  const longest = Math.max(...e.step_seconds);
  check(longest < 0.3 + 0.5, `[c] no step holds the absence (longest ${longest.toFixed(2)} s)`, e.step_seconds);
  check(e.choice_seconds.every((row) => row.every((c) => c === -1)), '[c] no robot chose: every choice time is -1');
  noPageErrors(again);
  await again.close();
  await stopServer(srv);
}

// ------------------------------------------------------------------ scenario d

const fileBytes = (f) => (fs.existsSync(f) ? fs.readFileSync(f) : null);
function sameBytes(a, b) { return a === null ? b === null : b !== null && a.equals(b); }

async function expectError(page, what, verb, body, wantStatus) {
  const raw = typeof body === 'string' ? body : JSON.stringify(body);
  const before = await page.evaluate(async () => (await (await fetch('/api/state')).json()).version);
  const r = await postFromPage(page, verb, raw);
  const after = await page.evaluate(async () => (await (await fetch('/api/state')).json()).version);
  const isErr = r.status >= 400 && r.status < 500 && r.json && typeof r.json.error === 'string' && r.json.error.length > 0;
  if (!isErr) fail(`[d] ${what}: POST /api/${verb} ${raw.slice(0, 80)} -> ${r.status} ${r.text}; expected a 4xx with "error"`);
  if (wantStatus && r.status !== wantStatus) {
    fail(`[d] ${what}: POST /api/${verb} ${raw.slice(0, 80)} -> ${r.status} ${r.text}; docs/human-demos.md says ${wantStatus}`);
  }
  if (after !== before) fail(`[d] ${what}: the error changed the state (version ${before} -> ${after})`);
  ok(`[d] ${what}: ${r.status} "${r.json.error}"`);
}

async function scenarioBadRequests() {
  const dir = path.join(OUT, 'd_bad');
  fs.mkdirSync(dir, {recursive: true});
  const rec = path.join(dir, 'bad.demo');
  fs.rmSync(rec, {force: true});
  const srv = await startServer(['--env', 'pp_easy', '--episodes', '2', '--seed', String(SEED), '--out', rec], 'd_bad_server');
  const page = await openPage(srv.url);
  let s = await pageState(page);
  const n = s.robots.length;
  let bytes = fileBytes(rec);

  await expectError(page, 'action before start', 'action', {robot: 0, action: 0}, 409);
  await expectError(page, 'next before the round is over', 'next', {}, 409);
  // the page shows the server's error line for a key pressed before Start
  await press(page, 'ArrowUp');
  await page.waitForFunction(() => document.getElementById('error').textContent.length > 0, {timeout: 5000})
    .catch(() => fail('[d] no #error text after an action key before Start'));
  const errText = await page.$eval('#error', (el) => el.textContent);
  check(/409/.test(errText), '[d] the page shows the server\'s error for an action before Start', errText);
  await shot(page, 'd_error_line');
  check(sameBytes(bytes, fileBytes(rec)), '[d] demo file unchanged by the requests before start');

  await press(page, 'Enter');
  s = await waitState(page, (st) => st.status === 'playing', null, 'playing');
  await expectError(page, 'unknown robot', 'action', {robot: n + 5, action: 0}, 400);
  await expectError(page, 'negative robot', 'action', {robot: -1, action: 0}, 400);
  await expectError(page, 'action out of range (7)', 'action', {robot: 0, action: 7}, 400);
  await expectError(page, 'action out of range (-1)', 'action', {robot: 0, action: -1}, 400);
  await expectError(page, `action ${s.robots[0].num_actions} (= num_actions)`, 'action', {robot: 0, action: s.robots[0].num_actions}, 400);
  await expectError(page, 'message in a no-comm round', 'message', {robot: 0, message: 1}, 409);
  await expectError(page, 'malformed JSON', 'action', '{"robot": 0, "action": ', 400);
  await expectError(page, 'JSON array body', 'action', '[0, 1]', 400);
  await expectError(page, 'oversized body (5000 bytes)', 'action',
    JSON.stringify({robot: 0, action: 0, pad: 'x'.repeat(5000)}), 413);
  s = await pageState(page);
  check(s.step === 0 && s.robots.every((r) => r.action === -1), '[d] bad requests chose no action',
    {step: s.step, actions: s.robots.map((r) => r.action)});

  // play the round to its end with "stay"/moves, then try a step after it ended
  for (let t = 0; t < s.max_steps; t++) {
    await playStepByKeys(page, Array.from({length: n}, (_, i) => (t + i) % 4), 0);
    s = await waitState(page, (st, t) => st.step > t || st.status !== 'playing', t, `step ${t} -> ${t + 1}`);
    if (s.status !== 'playing') break;
  }
  check(s.status === 'round_over', '[d] round over', s.status);
  await sleep(300);
  bytes = fileBytes(rec);
  await expectError(page, 'action after the round ended', 'action', {robot: 0, action: 0}, 409);
  await expectError(page, 'message after the round ended', 'message', {robot: 0, message: 0}, 409);
  await expectError(page, 'start while round_over', 'start', {}, 409);
  await expectError(page, 'malformed JSON after the round', 'next', '{"', 400);
  await expectError(page, 'oversized body after the round', 'next', `{"pad": "${'y'.repeat(6000)}"}`, 413);
  await sleep(300);
  check(sameBytes(bytes, fileBytes(rec)), '[d] demo file bytes unchanged by the bad requests after the round',
    `${bytes && bytes.length} -> ${fileBytes(rec) && fileBytes(rec).length}`);
  noPageErrors(page);
  await page.close();
  await stopServer(srv);
}

// ------------------------------------------------------------------ main

async function main() {
  if (!BIN) fail('usage: node record_test.mjs MIXTURE_BIN [OUT_DIR] (or env MIXTURE_BIN)');
  if (!fs.existsSync(BIN)) fail(`no mixture binary at ${BIN}`);
  fs.mkdirSync(OUT, {recursive: true});
  const help = await run(['record', '--help'], {timeoutMs: 20000});
  if (help.code !== 0) fail(`\`${BIN} record --help\` exited ${help.code}: ${(help.stderr || help.stdout).trim().slice(0, 500)}`);
  ok(`${BIN} has a record subcommand`);

  const browser = await launchBrowser('mixture-ui-chromium-');
  ok(`browser ${await browser.version()}`);
  if (ASSETS) ok(`the page comes from ${ASSETS} (MIXTURE_UI_ASSETS), the API from the server`);

  if (SCENARIOS.includes('d')) await scenarioBadRequests();
  if (SCENARIOS.includes('c')) await scenarioTick();
  if (SCENARIOS.includes('b')) await scenarioComm();
  if (SCENARIOS.includes('a')) {
    await scenarioHeuristicReplay('pp_easy');
    await scenarioHeuristicReplay('fc_easy');
  }
  console.log('PASS all record page checks');
}

await runMain(main, {failureShot: path.join(OUT, 'failure.png')});
