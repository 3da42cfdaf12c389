// Real-browser test of the `mixture study serve` pages: headless Debian chromium driven by
// puppeteer-core against the real server (docs/user-study.md, "HTTP API of study serve").
//
//   node tests/ui/study_test.mjs [MIXTURE_BIN] [OUT_DIR]
//
// MIXTURE_BIN (or argv[2]) is the mixture binary (the test runs a copy of it, and checks that it
// serves the pages of ui/assets, which compile into it: rebuild after editing them), OUT_DIR (or argv[3], default
// tests/ui/out_study) receives the study directory (OUT_DIR/study, recreated), the report
// (OUT_DIR/report), the server log and PNG screenshots of every screen.
// Three scripted participants walk through configs/study_test.pbtxt (one level, both
// conditions, two practice rounds, one round per cell, no tick) on the real pages: they type
// their id (or ask for one), fill the forms by keys and clicks, and play every round inside the
// page's <iframe> by pressing keys (a simple policy with per-participant noise and reaction
// delay; the game state comes from the iframe's window.mixtureView.state). Then: participant.json
// holds exactly what they entered, every round's demo file validates, `mixture study report`
// gives the means computed here; a closed tab resumes at the same round and step; bad requests
// (unknown participant, tampered forms, a second tab, a wrong token) get their 4xx with "error"
// and change nothing.
// Optional environment: CHROMIUM (default /usr/bin/chromium), PROTOCOL (default
// configs/study_test.pbtxt), MIXTURE_UI_ASSETS (a directory such as ui/assets: the browser then
// loads the pages from there through a local proxy that forwards the API to the server, to try
// edited pages without rebuilding the binary).
//
// Prints one line per check; exits non-zero at the first failure. The server is stopped on
// every exit path.
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import {fileURLToPath} from 'node:url';
import {
  ASSETS, check, fail, installCleanup, launchBrowser, ok, openTab, removeOnExit, runMain, runOk, saveScreenshot,
  setBin, sleep, spawnServer, stopServer,
} from './browser_util.mjs';

const HERE = path.dirname(fileURLToPath(import.meta.url));
const ROOT = path.resolve(HERE, '..', '..');
const BIN_ARG = process.argv[2] || process.env.MIXTURE_BIN;
const OUT = path.resolve(process.argv[3] || process.env.MIXTURE_UI_OUT || path.join(HERE, 'out_study'));
const PROTOCOL = path.resolve(process.env.PROTOCOL || path.join(ROOT, 'configs', 'study_test.pbtxt'));
const STUDY = path.join(OUT, 'study');
const REPORT = path.join(OUT, 'report');
const TAB_TIMEOUT_S = 8;            // kTabTimeoutSeconds of study/serve.h
const ACTION_KEYS = ['ArrowUp', 'ArrowRight', 'ArrowDown', 'ArrowLeft', 'Space', 'KeyE'];
const ACTION_KEYS_ALT = ['KeyW', 'KeyD', 'KeyS', 'KeyA', 'Space', 'KeyX'];
const TLX_NAMES = ['mental', 'physical', 'temporal', 'performance', 'effort', 'frustration'];

// JSON with object keys sorted (participant.json's objects come in alphabetical order).
function canon(v) {
  if (Array.isArray(v)) return `[${v.map(canon).join(',')}]`;
  if (v && typeof v === 'object') return `{${Object.keys(v).sort().map((k) => `${JSON.stringify(k)}:${canon(v[k])}`).join(',')}}`;
  return JSON.stringify(v);
}
const same = (a, b) => canon(a) === canon(b);
const T0 = Date.now();
const elapsed = () => `${((Date.now() - T0) / 1000).toFixed(1)} s`;

// ------------------------------------------------------------------ processes

installCleanup();

// Starts `mixture study serve`; resolves {url, serverUrl, proc, logPath} once the URL is printed
// (through the MIXTURE_UI_ASSETS proxy, "/" is study.html).
const startServer = () => spawnServer(['study', 'serve', '--protocol', PROTOCOL, '--dir', STUDY, '--port', '0', '--open-join'],
  path.join(OUT, 'server.log'), {rootPage: 'study.html'});

// ------------------------------------------------------------------ HTTP from the test

let SERVER = '';   // the server's own URL (not the proxy's)

async function call(method, p, body) {
  const init = {method, headers: {}};
  if (body !== undefined) {
    init.headers['Content-Type'] = 'application/json';
    init.body = typeof body === 'string' ? body : JSON.stringify(body);
  }
  const res = await fetch(new URL(p, SERVER), init);
  const text = await res.text();
  let json = null;
  try { json = JSON.parse(text); } catch (_) { /* not JSON */ }
  return {status: res.status, text: text.slice(0, 400), full: text, json};
}

const pjsonPath = (id) => path.join(STUDY, 'participants', id, 'participant.json');
const readP = (id) => JSON.parse(fs.readFileSync(pjsonPath(id), 'utf8'));
const pbytes = (id) => (fs.existsSync(pjsonPath(id)) ? fs.readFileSync(pjsonPath(id)) : null);

// A request that must fail with `want` and an "error", leaving participant.json of `id` as it was.
async function expectError(what, method, p, body, want, id) {
  const before = id ? pbytes(id) : null;
  const r = await call(method, p, body);
  const shown = typeof body === 'string' ? body : JSON.stringify(body);
  const desc = `${method} ${p.replace(/[0-9a-f]{32}/, '<token>')} ${shown === undefined ? '' : shown.slice(0, 90)}`;
  if (!(r.json && typeof r.json.error === 'string' && r.json.error.length > 0) || r.status !== want) {
    fail(`${what}: ${desc} -> ${r.status} ${r.text}; expected ${want} with an "error" field`);
  }
  if (id) {
    await sleep(50);
    const after = pbytes(id);
    if (!(before === null ? after === null : after !== null && before.equals(after))) {
      fail(`${what}: ${desc} -> ${r.status}, but participant.json of ${id} changed`);
    }
  }
  ok(`${what}: ${r.status} "${r.json.error}"${id ? ', participant.json unchanged' : ''}`);
  return r;
}

// ------------------------------------------------------------------ page helpers

let shotCount = 0;
async function shot(page, name) {
  await saveScreenshot(page, path.join(OUT, `${String(++shotCount).padStart(2, '0')}_${name}.png`), {fullPage: true});
}

const openPage = (url) => openTab(url, {width: 1280, height: 1000});

function noPageErrors(page, who) {
  if (page.pageErrors.length) fail(`${who}: page errors: ${page.pageErrors.join(' | ')}`);
}

const text = (page, sel) => page.$eval(sel, (e) => e.textContent).catch(() => null);
const studyStatus = (page) => page.evaluate(() => (window.mixtureStudy ? window.mixtureStudy.status : null));

async function waitFor(page, fn, arg, what, timeout = 15000) {
  try {
    await page.waitForFunction(fn, {polling: 20, timeout}, arg);
  } catch (e) {
    const st = await studyStatus(page).catch(() => null);
    const err = await text(page, '#error');
    fail(`timed out waiting for ${what}; #stage "${await text(page, '#stage')}", #error "${err}", ` +
      `status ${JSON.stringify(st && {stage: st.stage, round_key: st.round_key, practice_played: st.practice_played})}`);
  }
}

async function waitStage(page, stage, who, timeout = 15000) {
  await waitFor(page, (s) => {
    const e = document.getElementById('stage');
    return e && e.textContent === s && window.mixtureStudy && window.mixtureStudy.status.stage === s;
  }, stage, `${who}: stage ${stage}`, timeout);
}

async function waitVisible(page, sel, who, timeout = 15000) {
  await waitFor(page, (s) => {
    const e = document.querySelector(s);
    return e && !e.closest('[hidden]') && e.getClientRects().length > 0;
  }, sel, `${who}: ${sel} shown`, timeout);
}

// ------------------------------------------------------------------ the scripted participants

function mulberry32(seed) {
  let a = seed >>> 0;
  return () => {
    a = (a + 0x6D2B79F5) >>> 0;
    let t = a;
    t = Math.imul(t ^ (t >>> 15), t | 1);
    t ^= t + Math.imul(t ^ (t >>> 7), t | 61);
    return ((t ^ (t >>> 14)) >>> 0) / 4294967296;
  };
}

function stepToward(from, to) {
  const dx = to.x - from.x;
  const dy = to.y - from.y;
  if (dx === 0 && dy === 0) return 4;
  if (Math.abs(dx) >= Math.abs(dy)) return dx > 0 ? 1 : 3;
  return dy > 0 ? 2 : 0;
}

// One step of the participant's policy: perception robots sweep their band of rows, action
// robots go to the nearest fire seen (one fire each) and extinguish on it; with probability
// P.noise a robot does something random instead.
function policy(P, s) {
  const n = s.map_size;
  const fires = (s.fires || []).map((f) => ({x: f.x, y: f.y}));
  const perception = s.robots.filter((r) => r.class === 'perception');
  const taken = new Set();
  const actions = [];
  const messages = [];
  for (const r of s.robots) {
    let a = 4;
    if (r.class === 'perception') {
      const k = perception.indexOf(r);
      const band = perception.length > 0 ? Math.min(n - 1, Math.floor((k + 0.5) * n / perception.length)) : 0;
      P.sweep[r.index] = P.sweep[r.index] || (k % 2 ? -1 : 1);
      if (r.y !== band) {
        a = r.y < band ? 2 : 0;
      } else {
        let dir = P.sweep[r.index];
        if ((dir > 0 && r.x >= n - 1) || (dir < 0 && r.x <= 0)) dir = P.sweep[r.index] = -dir;
        a = dir > 0 ? 1 : 3;
      }
    } else {
      const on = fires.findIndex((f) => f.x === r.x && f.y === r.y);
      if (on >= 0 && r.num_actions > 5 && !taken.has(on)) {
        a = 5;
        taken.add(on);
      } else {
        let best = -1;
        let bestD = Infinity;
        fires.forEach((f, i) => {
          const d = Math.abs(f.x - r.x) + Math.abs(f.y - r.y);
          if (!taken.has(i) && d < bestD) { best = i; bestD = d; }
        });
        if (best >= 0) {
          taken.add(best);
          a = stepToward(r, fires[best]);
        } else {
          a = stepToward(r, {x: Math.floor(n / 2), y: Math.floor(n / 2)});   // wait in the middle
        }
      }
    }
    if (P.rng() < P.noise) a = Math.floor(P.rng() * r.num_actions);
    actions.push(a);
    // with comm: a perception robot names the cell of a fire it sees, others send 'A'
    let m = 0;
    if (r.class === 'perception') {
      const seen = fires.find((f) => Math.abs(f.x - r.x) <= s.vision && Math.abs(f.y - r.y) <= s.vision);
      if (seen) m = (seen.y * n + seen.x) % 26;
    }
    if (P.rng() < P.noise) m = Math.floor(P.rng() * 26);
    messages.push(m);
  }
  return {actions, messages};
}

async function playFrame(page) {
  const handle = await page.$('#play-frame');
  if (!handle) fail('no #play-frame');
  const frame = await handle.contentFrame();
  if (!frame) fail('#play-frame has no frame');
  return frame;
}

async function frameState(frame) {
  return frame.evaluate(() => (window.mixtureView ? window.mixtureView.state : null));
}

// Plays the round shown in the page's iframe (from its start, or from where it is when resumed)
// until it ends or `stopAfter` steps were played in this call. Answers what the game showed.
async function playRound(page, P, opts = {}) {
  const who = P.who;
  const st = await studyStatus(page);
  const key = st.round_key;
  await waitFor(page, (k) => {
    const f = document.getElementById('play-frame');
    return f && f.getAttribute('src').endsWith(`/play/${k}/`);
  }, key, `${who}: the iframe of ${key}`);
  await page.bringToFront();
  let frame = await playFrame(page);
  try {
    await frame.waitForFunction(() => window.mixtureView && window.mixtureView.state &&
      document.getElementById('grid'), {polling: 20, timeout: 15000});
  } catch (_) {
    fail(`${who}: the record page in the iframe of ${key} never got a state`);
  }
  // keys go to the focused iframe: the study page focuses it when it loads
  if (opts.checkFocus) {
    await waitFor(page, () => document.activeElement && document.activeElement.id === 'play-frame', null,
      `${who}: the study page focuses the game's iframe`, 5000);
    ok(`${who}: the game's iframe has the keyboard focus once loaded`);
  }
  await frame.evaluate(() => window.focus());
  let s = await frameState(frame);
  if (s.status === 'ready') {
    await page.keyboard.press('Enter');
    try {
      await frame.waitForFunction(() => window.mixtureView.state.status === 'playing', {polling: 15, timeout: 10000});
    } catch (_) {
      fail(`${who}: Enter in the iframe did not start ${key} (status ${(await frameState(frame)).status}; ` +
        `#error "${await frame.$eval('#error', (e) => e.textContent)}")`);
    }
    s = await frameState(frame);
  }
  if (s.status !== 'playing') fail(`${who}: ${key} is ${s.status}, expected ready or playing`);
  const comm = !!s.with_comm;
  let played = 0;
  while (s.status === 'playing') {
    if (opts.stopAfter !== undefined && played >= opts.stopAfter) return {stopped: true, state: s, key};
    if (P.delayMs) await sleep(P.delayMs * (0.5 + P.rng()));
    const {actions, messages} = policy(P, s);
    const keys = P.rng() < 0.5 ? ACTION_KEYS : ACTION_KEYS_ALT;
    for (let i = 0; i < s.robots.length; i++) {
      await page.keyboard.press(`Digit${i + 1}`);
      if (comm) await frame.click(`#palette button[data-message="${messages[i]}"]`);
      await page.keyboard.press(keys[actions[i]]);
    }
    const t = s.step;
    let next = null;
    try {
      const h = await frame.waitForFunction((t) => {
        const v = window.mixtureView.state;
        return v.step > t || v.status !== 'playing' ? v : null;
      }, {polling: 10, timeout: 10000}, t);
      next = await h.jsonValue();
    } catch (e) {
      // anything but a timeout: the frame is gone (the round ended and the study page moved on
      // at once); the server says how it ended
      if (e && e.name === 'TimeoutError') {
        const v = await frameState(frame);
        fail(`${who}: ${key} step ${t} did not advance after keys for every robot (actions ` +
          `${JSON.stringify(v.robots.map((r) => r.action))}, messages ${JSON.stringify(v.robots.map((r) => r.message))}; ` +
          `#error "${await frame.$eval('#error', (e) => e.textContent)}")`);
      }
    }
    if (!next || next.status !== 'playing') {
      // over: the finished round's page stays readable at its play_url until the next one ends
      const r = await call('GET', `${st.play_url}api/state`);
      if (r.status !== 200 || !r.json) fail(`${who}: GET ${key}'s api/state after its end -> ${r.status} ${r.text}`);
      next = r.json;
    }
    s = next;
    played++;
  }
  if (s.status !== 'round_over' && s.status !== 'finished') fail(`${who}: ${key} ended as ${s.status}`);
  const lr = s.last_round;
  if (!lr) fail(`${who}: ${key} over without last_round`);
  return {key, won: lr.won, steps: lr.steps, score: lr.score, stats: s.stats, comm};
}

// After a round: the study page moves on to the next round_key (or stage).
async function waitRoundLeft(page, key, who) {
  await waitFor(page, (k) => {
    const st = window.mixtureStudy && window.mixtureStudy.status;
    return st && st.round_key !== k;
  }, key, `${who}: the study page leaves round ${key}`);
}

// ------------------------------------------------------------------ forms

async function fillDemographics(page, P) {
  await page.select('#demo-age', P.demo.age);
  await page.select('#demo-gaming', P.demo.gaming);
  await page.click('#demo-robotics');
  await page.keyboard.type(P.demo.robotics);
  await page.click('#submit-btn');
}

async function fillTlx(page, tlx) {
  for (const name of TLX_NAMES) {
    const sel = `#tlx-form input[name="${name}"]`;
    await page.focus(sel);
    await page.keyboard.press('Home');
    for (let k = 0; k < tlx[name] / 5; k++) await page.keyboard.press('ArrowRight');
    const v = await page.$eval(sel, (e) => Number(e.value));
    if (v !== tlx[name]) fail(`TLX slider ${name} shows ${v} after the keys for ${tlx[name]}`);
  }
}

async function fillSus(page, sus) {
  for (let i = 0; i < sus.length; i++) await page.click(`#sus${i + 1}-${sus[i]}`);
}

function susScore(sus) {
  let s = 0;
  sus.forEach((x, i) => { s += i % 2 === 0 ? x - 1 : 5 - x; });
  return 2.5 * s;
}
const tlxScore = (t) => TLX_NAMES.reduce((a, n) => a + t[n], 0) / TLX_NAMES.length;
const mean = (v) => v.reduce((a, b) => a + b, 0) / v.length;

function answersFor(P, condition) {
  const r = mulberry32(P.seed * 31 + (condition === 'withComm' ? 7 : 3));
  const tlx = {};
  for (const n of TLX_NAMES) tlx[n] = 5 * Math.floor(r() * 21);
  const sus = Array.from({length: 10}, () => 1 + Math.floor(r() * 5));
  return {tlx, sus};
}

// ------------------------------------------------------------------ bad requests

async function badDemographics(page, id, token) {
  const base = `/api/p/${id}/${token}`;
  const good = {age: '25-34', gaming: 'weekly', robotics: 'x'};
  await expectError('demographics: a choice not offered', 'POST', `${base}/demographics`,
    {answers: {...good, gaming: 'hourly'}}, 400, id);
  await expectError('demographics: a field missing', 'POST', `${base}/demographics`,
    {answers: {age: '25-34', gaming: 'weekly'}}, 400, id);
  await expectError('demographics: a field the study does not ask', 'POST', `${base}/demographics`,
    {answers: {...good, shoe: '42'}}, 400, id);
  await expectError('demographics: free text with a control character', 'POST', `${base}/demographics`,
    {answers: {...good, robotics: 'a\u0007b'}}, 400, id);
  await expectError('demographics: free text over 200 characters', 'POST', `${base}/demographics`,
    {answers: {...good, robotics: 'y'.repeat(201)}}, 400, id);
  await expectError('TLX before its turn', 'POST', `${base}/tlx`,
    {mental: 5, physical: 5, temporal: 5, performance: 5, effort: 5, frustration: 5}, 409, id);
  await expectError('continue before the demographics', 'POST', `${base}/continue`, {}, 409, id);
  // the same through the page: a tampered <select> (an option the study does not offer)
  const before = pbytes(id);
  await page.evaluate(() => {
    const sel = document.getElementById('demo-age');
    const o = document.createElement('option');
    o.value = '17'; o.textContent = '17';
    sel.appendChild(o);
    sel.value = '17';
  });
  await page.select('#demo-gaming', 'never');
  await page.click('#submit-btn');
  await waitFor(page, () => /400/.test(document.getElementById('error').textContent), null,
    'the page shows the 400 of a tampered choice');
  const err = await text(page, '#error');
  check(/not one of its choices/.test(err), 'the page shows the server\'s error for a tampered choice', err);
  await sleep(100);
  check(before.equals(pbytes(id)), 'participant.json unchanged by the tampered form');
  check((await text(page, '#stage')) === 'demographics', 'still at demographics after the tampered form');
  await shot(page, 'demographics_tampered_error');
  await page.evaluate(() => {
    const sel = document.getElementById('demo-age');
    sel.removeChild(sel.lastChild);
    sel.value = '';
  });
}

async function badTlx(id, token) {
  const base = `/api/p/${id}/${token}`;
  const good = {mental: 35, physical: 10, temporal: 40, performance: 20, effort: 30, frustration: 15};
  await expectError('TLX 103', 'POST', `${base}/tlx`, {...good, mental: 103}, 400, id);
  await expectError('TLX -5', 'POST', `${base}/tlx`, {...good, effort: -5}, 400, id);
  await expectError('TLX 37 (not a step of 5)', 'POST', `${base}/tlx`, {...good, temporal: 37}, 400, id);
  await expectError('TLX 12.5 (not an integer)', 'POST', `${base}/tlx`, {...good, physical: 12.5}, 400, id);
  await expectError('TLX "50" (a string)', 'POST', `${base}/tlx`, {...good, frustration: '50'}, 400, id);
  const {frustration, ...five} = good;
  await expectError('TLX with a subscale missing', 'POST', `${base}/tlx`, five, 400, id);
  await expectError('TLX with an extra field', 'POST', `${base}/tlx`, {...good, fun: 5}, 400, id);
  await expectError('SUS before its turn', 'POST', `${base}/sus`, {answers: [3, 3, 3, 3, 3, 3, 3, 3, 3, 3]}, 409, id);
  await expectError('a JSON array body', 'POST', `${base}/tlx`, '[1, 2]', 400, id);
  await expectError('malformed JSON', 'POST', `${base}/tlx`, '{"mental": ', 400, id);
  await expectError('a body over 4 KiB', 'POST', `${base}/tlx`, JSON.stringify({...good, pad: 'z'.repeat(5000)}), 413, id);
}

async function badSus(id, token) {
  const base = `/api/p/${id}/${token}`;
  await expectError('SUS 6', 'POST', `${base}/sus`, {answers: [4, 2, 4, 1, 6, 2, 4, 2, 4, 2]}, 400, id);
  await expectError('SUS 0', 'POST', `${base}/sus`, {answers: [0, 2, 4, 1, 5, 2, 4, 2, 4, 2]}, 400, id);
  await expectError('SUS with nine answers', 'POST', `${base}/sus`, {answers: [4, 2, 4, 1, 5, 2, 4, 2, 4]}, 400, id);
  await expectError('SUS 2.5', 'POST', `${base}/sus`, {answers: [4, 2.5, 4, 1, 5, 2, 4, 2, 4, 2]}, 400, id);
  await expectError('SUS not an array', 'POST', `${base}/sus`, {answers: {a: 1}}, 400, id);
}

async function badAccess(id, token) {
  const other = 'f'.repeat(32) === token ? 'e'.repeat(32) : 'f'.repeat(32);
  await expectError('unknown participant: status', 'GET', `/api/p/nobody/${token}/status`, undefined, 404, id);
  await expectError('unknown participant: tlx', 'POST', `/api/p/nobody/${token}/tlx`,
    {mental: 5, physical: 5, temporal: 5, performance: 5, effort: 5, frustration: 5}, 404, id);
  await expectError('wrong token: status', 'GET', `/api/p/${id}/${other}/status`, undefined, 403, id);
  await expectError('wrong token: demographics', 'POST', `/api/p/${id}/${other}/demographics`,
    {answers: {age: '25-34', gaming: 'weekly', robotics: 'x'}}, 403, id);
  await expectError('wrong token: not a token', 'GET', `/api/p/${id}/abc/status`, undefined, 403, id);
  await expectError('wrong token: the play page API', 'GET', `/study/p/${id}/${other}/play/x/api/state`, undefined, 403, id);
  await expectError('a second tab joining an active id', 'POST', '/api/join', {id}, 409, id);
  await expectError('join with an invalid id', 'POST', '/api/join', {id: 'bad id!'}, 400);
  await expectError('join with a 33-character id', 'POST', '/api/join', {id: 'a'.repeat(33)}, 400);
  const r = await call('GET', `/api/p/${id}/${token}/status`);
  check(r.status === 200 && r.json.id === id, 'the active tab\'s token still works after the refused join', r.status);
}

// Tampers the shown form in the page, presses Submit: the page must show the server's 400 and
// participant.json stay as it was.
async function pageTamper(page, P, tamper, want, what, restore) {
  const before = pbytes(P.id);
  const stage = await text(page, '#stage');
  await page.evaluate(tamper);
  await page.click('#submit-btn');
  await waitFor(page, (re) => new RegExp(re).test(document.getElementById('error').textContent), want.source,
    `${P.who}: the page shows the 400 of a ${what}`);
  await sleep(100);
  check(before.equals(pbytes(P.id)) && (await text(page, '#stage')) === stage,
    `${P.who}: ${what}: the page shows "${await text(page, '#error')}", participant.json unchanged`);
  await page.evaluate(restore);
}

// ------------------------------------------------------------------ one participant

// P: {who, id (typed; '' = assign), seed, noise, delayMs, demo, practice: [n per block],
//     bad (run the bad-input checks), resume (close the tab mid-round in block 0)}
async function participant(srv, P) {
  const first = shotCount === 0;
  let page = await openPage(srv.url);
  await waitVisible(page, '#join-id', P.who);
  check((await text(page, '#stage')) === 'welcome', `${P.who}: the page opens on the welcome screen`);
  if (first) await shot(page, 'welcome');
  if (P.id) {
    await page.click('#join-id');
    await page.keyboard.type(P.id);
    await page.click('#join-btn');
  } else {
    await page.click('#assign-btn');
  }
  await waitStage(page, 'demographics', P.who);
  const sess = await page.evaluate(() => JSON.parse(sessionStorage.getItem('mixture-study')));
  if (!P.id) {
    check(/^p\d{3}$/.test(sess.id), `${P.who}: "assign me an id" gave ${sess.id}`, sess.id);
    P.id = sess.id;
  }
  check(sess.id === P.id && /^[0-9a-f]{32}$/.test(sess.token), `${P.who}: joined as ${P.id}, {id, token} in sessionStorage`);
  P.who = `${P.who} (${P.id})`;
  let token = sess.token;
  const st0 = await studyStatus(page);
  const welcome = await text(page, '#screen');
  check(welcome.includes(st0.welcome.slice(0, 60)), `${P.who}: the protocol's welcome text is shown`);
  const fields = await page.$$eval('#demo-form select, #demo-form input', (es) => es.map((e) => `${e.tagName}:${e.name}`));
  check(JSON.stringify(fields) === JSON.stringify(['SELECT:age', 'SELECT:gaming', 'INPUT:robotics']),
    `${P.who}: demographics form has selects for choice fields and a text input for free text`, fields);
  if (first) await shot(page, 'demographics');
  if (P.bad) {
    await badAccess(P.id, token);
    await badDemographics(page, P.id, token);
  }
  await fillDemographics(page, P);
  await waitStage(page, 'instructions', P.who);
  check(same(readP(P.id).demographics, P.demo),
    `${P.who}: participant.json holds the demographics entered`, readP(P.id).demographics);
  const order = readP(P.id).order.map((c) => c.condition);
  P.order = order;
  P.rounds = [];
  P.answers = {};

  for (let block = 0; block < order.length; block++) {
    const cond = order[block];
    let st = await studyStatus(page);
    check(st.condition === cond, `${P.who}: block ${block + 1} is ${cond}, as participant.json's order says`, st.condition);
    const progress = await text(page, '#progress');
    check(progress === `part ${block + 1} of ${order.length}`, `${P.who}: progress line "${progress}"`, progress);
    const instr = await text(page, '#screen');
    check(instr.includes(st.instructions.slice(0, 50)), `${P.who}: ${cond} instructions shown`);
    if (first) await shot(page, `instructions_${cond}`);
    if (P.reload && block === 0) {
      await page.reload({waitUntil: 'load'});
      await waitStage(page, 'instructions', P.who);
      const again = await page.evaluate(() => JSON.parse(sessionStorage.getItem('mixture-study')));
      check(again.token === token && (await text(page, '#error')) === '',
        `${P.who}: a reload of the tab resumes at instructions with the same token`);
    }
    await page.click('#continue-btn');
    await waitStage(page, 'practice', P.who);

    // practice: P.practice[block] rounds played, then "go on" (or the stage moves on by itself)
    const want = P.practice[block];
    for (let k = 0; k < want; k++) {
      if (k > 0) {
        await waitVisible(page, '#practice-again-btn', P.who);
        const res = await text(page, '#last-result');
        check(/practice round/.test(res) && /score/.test(res), `${P.who}: the practice round's result is shown`, res);
        if (P.shots) await shot(page, 'practice_between');
        await page.click('#practice-again-btn');
      }
      await waitVisible(page, '#play-frame', P.who);
      if (P.shots && k === 0) await shot(page, `practice_${cond}`);
      const r = await playRound(page, P, {checkFocus: P.shots && k === 0});
      r.practice = true; r.condition = cond; r.round = k;
      P.rounds.push(r);
      ok(`${P.who}: practice ${r.key}: ${r.won ? 'won' : 'not won'} in ${r.steps} steps, score ${r.score} (${elapsed()})`);
      await waitRoundLeft(page, r.key, P.who);
    }
    st = await studyStatus(page);
    if (want < st.practice_rounds) {
      await waitVisible(page, '#go-on-btn', P.who);
      await page.click('#go-on-btn');
    }
    await waitStage(page, 'round', P.who);
    await waitVisible(page, '#play-frame', P.who);

    // the condition's round (one level, one round per cell)
    st = await studyStatus(page);
    let r;
    if (P.resume && block === 0) {
      r = await resumeCheck(srv, page, P, st);
      page = r.page;
      token = r.token;
      r = r.result;
    } else {
      if (P.shots) await shot(page, `round_${cond}`);
      r = await playRound(page, P);
    }
    r.practice = false; r.condition = cond; r.round = 0;
    P.rounds.push(r);
    ok(`${P.who}: round ${r.key}: ${r.won ? 'won' : 'not won'} in ${r.steps} steps, score ${r.score} (${elapsed()})`);
    await waitStage(page, 'tlx', P.who);
    const res = await text(page, '#last-result');
    check(res && res.includes(`score ${r.score}`), `${P.who}: the last round's result is shown with the TLX form`, res);
    const prog = await text(page, '#progress');
    check(prog === `part ${block + 1} of ${order.length}`, `${P.who}: progress line "${prog}" at the questionnaires`, prog);

    // questionnaires
    const ans = answersFor(P, cond);
    P.answers[cond] = ans;
    const sliders = await page.$$eval('#tlx-form input[type=range]', (es) => es.map((e) => `${e.name}:${e.min}-${e.max}/${e.step}`));
    check(JSON.stringify(sliders) === JSON.stringify(TLX_NAMES.map((n) => `${n}:0-100/5`)),
      `${P.who}: TLX form has the six sliders 0-100 step 5`, sliders);
    if (first) {
      const labels = await text(page, '#tlx-form');
      for (const t of ['Mental Demand', 'Physical Demand', 'Temporal Demand', 'Performance', 'Effort', 'Frustration']) {
        if (!labels.includes(t)) fail(`TLX form lacks "${t}"`);
      }
      ok('TLX form names the six subscales');
    }
    if (P.bad && block === 0) {
      await badTlx(P.id, token);
      // through the page: a slider tampered to 103
      await pageTamper(page, P, () => {
        const e = document.querySelector('#tlx-form input[name="mental"]');
        e.max = '200';
        e.value = '103';
      }, /TLX mental: 0 to 100/, 'TLX slider tampered to 103', () => {
        const e = document.querySelector('#tlx-form input[name="mental"]');
        e.max = '100';
      });
    }
    await fillTlx(page, ans.tlx);
    if (first && block === 0) await shot(page, 'tlx');
    await page.click('#submit-btn');
    await waitStage(page, 'sus', P.who);
    const radios = await page.$$eval('#sus-form input[type=radio]', (es) => es.map((e) => `${e.name}=${e.value}`));
    check(radios.length === 50 && radios[0] === 'sus1=1' && radios[49] === 'sus10=5',
      `${P.who}: SUS form has ten items of five radios`, radios.length);
    if (P.bad && block === 0) {
      await badSus(P.id, token);
      // the page refuses to send an incomplete form
      await fillSus(page, ans.sus.slice(0, 9));
      const before = pbytes(P.id);
      await page.click('#submit-btn');
      await waitFor(page, () => /statement 10/.test(document.getElementById('error').textContent), null,
        'the page asks for the unanswered SUS statement');
      check(before.equals(pbytes(P.id)) && (await text(page, '#stage')) === 'sus',
        `${P.who}: an incomplete SUS form is not sent`);
    }
    if (P.bad && block === 0) {
      await fillSus(page, ans.sus);
      await pageTamper(page, P, () => {
        const e = document.querySelector('#sus-form input[name="sus5"]:checked');
        e.dataset.was = e.value;
        e.value = '6';
      }, /SUS item 5: an integer 1 to 5/, 'SUS radio tampered to 6', () => {
        const e = document.querySelector('#sus-form input[data-was]');
        e.value = e.dataset.was;
      });
    }
    await fillSus(page, ans.sus);
    if (first && block === 0) await shot(page, 'sus');
    await page.click('#submit-btn');
    await waitStage(page, block + 1 < order.length ? 'instructions' : 'done', P.who);
    const q = readP(P.id).questionnaires[cond];
    check(q && same(q.tlx, ans.tlx) && same(q.sus, ans.sus),
      `${P.who}: participant.json holds the ${cond} TLX and SUS entered`, {stored: q, entered: ans});
  }
  await waitVisible(page, '#done', P.who);
  check((await text(page, '#progress')) === `all ${order.length} parts done`, `${P.who}: closing screen`);
  if (first) await shot(page, 'done');
  noPageErrors(page, P.who);
  await page.close();
}

// Participant closes the tab after a few steps of a round, opens a new one and joins with the
// same id: refused (409) while the old tab counts as active, then the page's retries get in and
// the same round goes on from the same step.
async function resumeCheck(srv, page, P, st) {
  const key = st.round_key;
  const part = await playRound(page, P, {stopAfter: 4});
  check(part.stopped, `${P.who}: played 4 steps of ${key}`);
  const before = part.state;
  await shot(page, 'round_before_close');
  await page.close();
  const closedAt = Date.now();
  ok(`${P.who}: closed the tab in ${key} at step ${before.step}`);
  const page2 = await openPage(srv.url);
  await waitVisible(page2, '#join-id', P.who);
  await page2.click('#join-id');
  await page2.keyboard.type(P.id);
  await page2.click('#join-btn');
  await waitFor(page2, () => /another tab/.test(document.getElementById('error').textContent), null,
    `${P.who}: the new tab shows the 409 while the old one counts as active`, 5000);
  const err = await text(page2, '#error');
  check(/409|another tab/.test(err) && /trying again/.test(err), `${P.who}: the new tab shows the 409's reason and retries`, err);
  await shot(page2, 'join_409_retrying');
  await waitStage(page2, 'round', P.who, (TAB_TIMEOUT_S + 8) * 1000);
  const waited = (Date.now() - closedAt) / 1000;
  check(waited >= TAB_TIMEOUT_S - 1.5, `${P.who}: joined again ${waited.toFixed(1)} s after the tab closed (idle timeout ${TAB_TIMEOUT_S} s)`);
  const st2 = await studyStatus(page2);
  check(st2.round_key === key, `${P.who}: resumed at the same round ${key}`, st2.round_key);
  const sess = await page2.evaluate(() => JSON.parse(sessionStorage.getItem('mixture-study')));
  await waitVisible(page2, '#play-frame', P.who);
  const frame = await playFrame(page2);
  await frame.waitForFunction(() => window.mixtureView && window.mixtureView.state, {polling: 20, timeout: 10000});
  const s = await frameState(frame);
  const pos = (x) => JSON.stringify(x.robots.map((r) => [r.x, r.y]));
  check(s.status === 'playing' && s.step === before.step && pos(s) === pos(before),
    `${P.who}: the round goes on at step ${before.step} with the robots where they were`,
    {status: s.status, step: s.step});
  await shot(page2, 'round_resumed');
  const result = await playRound(page2, P);
  return {page: page2, token: sess.token, result};
}

// ------------------------------------------------------------------ after the study

async function checkFiles(P) {
  const p = readP(P.id);
  check(p.done === true, `${P.who}: participant.json done`);
  check(same(p.demographics, P.demo), `${P.who}: demographics still as entered`);
  for (const cond of P.order) {
    const q = p.questionnaires[cond];
    if (!q || !same(q.tlx, P.answers[cond].tlx) || !same(q.sus, P.answers[cond].sus)) {
      fail(`${P.who}: ${cond} questionnaires ${JSON.stringify(q)}, entered ${JSON.stringify(P.answers[cond])}`);
    }
  }
  check(Object.keys(p.questionnaires).sort().join() === [...P.order].sort().join(),
    `${P.who}: questionnaires of exactly the two conditions`, Object.keys(p.questionnaires));
  check(p.rounds.length === P.rounds.length, `${P.who}: participant.json lists the ${P.rounds.length} rounds played`,
    p.rounds.map((r) => r.file));
  for (let i = 0; i < P.rounds.length; i++) {
    const a = p.rounds[i];
    const b = P.rounds[i];
    const file = `${b.key}.demo`;
    const want = {condition: b.condition, practice: b.practice, round: b.round, file, won: b.won, steps: b.steps,
      score: b.score, fires_found: b.stats.fires_found, fires_extinguished: b.stats.fires_extinguished};
    const got = Object.fromEntries(Object.keys(want).map((k) => [k, a[k]]));
    if (JSON.stringify(got) !== JSON.stringify(want)) {
      fail(`${P.who}: round ${i} in participant.json ${JSON.stringify(got)}, the game showed ${JSON.stringify(want)}`);
    }
    if (!(typeof a.seconds_per_step === 'number' && a.seconds_per_step > 0)) {
      fail(`${P.who}: round ${i} seconds_per_step ${a.seconds_per_step}`);
    }
    const full = path.join(STUDY, 'participants', P.id, file);
    if (!fs.existsSync(full)) fail(`${P.who}: no demo file ${full}`);
    await runOk(['demos', 'validate', full, '--env', 'sfc_easy'], `demos validate ${file}`);
    const ex = JSON.parse(await runOk(['demos', 'export', full, '--json'], `demos export ${file}`));
    const eps = ex.episodes || [];
    if (eps.length !== 1 || eps[0].length !== b.steps) {
      fail(`${P.who}: ${file} holds ${eps.length} episodes (length ${eps[0] && eps[0].length}), expected 1 of ${b.steps}`);
    }
    if (b.comm && !Array.isArray(eps[0].messages)) fail(`${P.who}: ${file} (withComm) has no messages`);
    if (!b.comm && Array.isArray(eps[0].messages) && eps[0].messages.length) fail(`${P.who}: ${file} (noComm) has messages`);
  }
  ok(`${P.who}: ${P.rounds.length} rounds recorded with their scores; every demo file validates (one episode each, ` +
    'messages only in withComm)');
  const files = fs.readdirSync(path.join(STUDY, 'participants', P.id)).filter((f) => f.endsWith('.demo')).sort();
  const want = P.rounds.map((r) => `${r.key}.demo`).sort();
  check(JSON.stringify(files) === JSON.stringify(want), `${P.who}: the demo files are exactly the rounds played`, files);
}

function parseCsv(file) {
  const lines = fs.readFileSync(file, 'utf8').trim().split('\n');
  const head = lines[0].split(',');
  return lines.slice(1).map((l) => Object.fromEntries(l.split(',').map((v, i) => [head[i], v])));
}
const near = (a, b) => Math.abs(Number(a) - b) <= 1e-6 * Math.max(1, Math.abs(b));

async function checkReport(people) {
  fs.rmSync(REPORT, {recursive: true, force: true});
  await runOk(['study', 'report', STUDY, '--out', REPORT, '--no-plots'], 'study report');
  for (const f of ['report.md', 'questionnaires.csv', 'performance.csv', 'tests.csv', 'participant_questionnaires.csv']) {
    if (!fs.existsSync(path.join(REPORT, f))) fail(`study report wrote no ${f}`);
  }
  ok('mixture study report wrote report.md and its CSV files');
  const q = parseCsv(path.join(REPORT, 'questionnaires.csv'));
  for (const cond of ['noComm', 'withComm']) {
    const row = q.find((r) => r.condition === cond);
    if (!row) fail(`questionnaires.csv has no ${cond} row`);
    const tlx = people.map((P) => tlxScore(P.answers[cond].tlx));
    const sus = people.map((P) => susScore(P.answers[cond].sus));
    const want = {participants: people.length, tlx_mean: mean(tlx), sus_mean: mean(sus)};
    for (const n of TLX_NAMES) want[`${n}_mean`] = mean(people.map((P) => P.answers[cond].tlx[n]));
    const bad = Object.entries(want).filter(([k, v]) => !near(row[k], v));
    check(bad.length === 0, `report ${cond}: raw TLX mean ${want.tlx_mean.toFixed(3)}, SUS mean ${want.sus_mean.toFixed(3)} and the ` +
      'subscale means match the answers entered', bad.map(([k, v]) => `${k}: report ${row[k]}, entered ${v}`).join('; '));
  }
  const pq = parseCsv(path.join(REPORT, 'participant_questionnaires.csv'));
  for (const P of people) {
    for (const cond of P.order) {
      const row = pq.find((r) => r.participant === P.id && r.condition === cond);
      if (!row || !near(row.tlx, tlxScore(P.answers[cond].tlx)) || !near(row.sus, susScore(P.answers[cond].sus))) {
        fail(`participant_questionnaires.csv ${P.id} ${cond}: ${JSON.stringify(row)}; entered TLX ` +
          `${tlxScore(P.answers[cond].tlx)}, SUS ${susScore(P.answers[cond].sus)}`);
      }
    }
  }
  ok('report participant_questionnaires.csv: every participant\'s raw TLX and SUS score');
  const perf = parseCsv(path.join(REPORT, 'performance.csv'));
  for (const cond of ['noComm', 'withComm']) {
    const row = perf.find((r) => r.condition === cond && r.level === 'easy');
    const rounds = people.map((P) => P.rounds.find((r) => !r.practice && r.condition === cond));
    const want = {participants: people.length, rounds: rounds.length, score_mean: mean(rounds.map((r) => r.score)),
      tasks_mean: mean(rounds.map((r) => r.stats.fires_extinguished)),
      win_rate: rounds.filter((r) => r.won).length / rounds.length};
    const bad = Object.entries(want).filter(([k, v]) => !row || !near(row[k], v));
    check(bad.length === 0, `report performance ${cond}/easy: score mean ${want.score_mean.toFixed(2)}, tasks, win rate ` +
      `${want.win_rate.toFixed(2)} as played (practice rounds left out)`,
    bad.map(([k, v]) => `${k}: report ${row && row[k]}, played ${v}`).join('; '));
  }
}

// ------------------------------------------------------------------ main

async function main() {
  if (!BIN_ARG) fail('usage: node study_test.mjs MIXTURE_BIN [OUT_DIR] (or env MIXTURE_BIN)');
  if (!fs.existsSync(BIN_ARG)) fail(`no mixture binary at ${BIN_ARG}`);
  // The test runs a private copy of the binary: a rebuild of the checkout's binary meanwhile
  // (another build through the lock relinks it in place) must not pull it from under the test.
  const bin = path.join(removeOnExit(fs.mkdtempSync(path.join(os.tmpdir(), 'mixture-study-bin-'))), 'mixture');
  fs.copyFileSync(BIN_ARG, bin);
  fs.chmodSync(bin, 0o755);
  setBin(bin);
  ok(`testing a copy of ${BIN_ARG}`);
  fs.mkdirSync(OUT, {recursive: true});
  for (const f of fs.readdirSync(OUT)) if (f.endsWith('.png')) fs.rmSync(path.join(OUT, f));
  fs.rmSync(STUDY, {recursive: true, force: true});
  const srv = await startServer();
  SERVER = srv.serverUrl;
  ok(`study server at ${srv.serverUrl}${ASSETS ? ` (pages from ${ASSETS} through ${srv.url})` : ''}`);
  const home = await call('GET', '/');
  check(home.status === 200 && /<script src="study\.js">/.test(home.full), 'GET / is the study page', home.status);
  if (!ASSETS) {
    // the pages are compiled into the binary: a binary older than ui/assets tests old pages
    for (const f of ['study.html', 'study.js', 'style.css']) {
      const src = path.join(ROOT, 'ui', 'assets', f);
      const got = await call('GET', `/${f}`);
      if (fs.existsSync(src) && got.full !== fs.readFileSync(src, 'utf8')) {
        fail(`the binary's ${f} differs from ${src}: rebuild the binary (or set MIXTURE_UI_ASSETS=ui/assets)`);
      }
    }
    ok('the binary serves the pages of ui/assets (study.html, study.js, style.css)');
  }

  const browser = await launchBrowser('mixture-study-chromium-');
  ok(`browser ${await browser.version()}`);

  const people = [
    {who: 'A', id: 'alice', seed: 1, noise: 0.05, delayMs: 0, practice: [2, 0], bad: true, shots: true,
      demo: {age: '25-34', gaming: 'weekly', robotics: 'built a line follower once'}},
    {who: 'B', id: 'bob', seed: 2, noise: 0.2, delayMs: 15, practice: [0, 1], reload: true,
      demo: {age: '55+', gaming: 'never', robotics: ''}},
    {who: 'C', id: '', seed: 3, noise: 0.4, delayMs: 30, practice: [1, 0], resume: true,
      demo: {age: '18-24', gaming: 'daily', robotics: 'Roboter-AG, "FIRST" team & <lab> 2 years'}},
  ];
  for (const P of people) {
    P.rng = mulberry32(P.seed * 7919);
    P.sweep = {};
    await participant(srv, P);
    ok(`${P.who} finished the study (${elapsed()})`);
  }
  const orders = new Set(people.map((P) => P.order.join(',')));
  check(orders.size === 2, 'the participants played both counterbalanced orders', [...orders]);

  for (const P of people) await checkFiles(P);
  await checkReport(people);
  await stopServer(srv);
  ok(`server stopped (${elapsed()})`);
  console.log(`PASS all study page checks in ${elapsed()}`);
}

await runMain(main, {failureShot: path.join(OUT, 'failure.png'), fullPage: true});
