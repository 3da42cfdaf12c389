// The documentation's screenshots of the record / watch page, taken in headless chromium from
// the real server (the page compiled into the binary):
//
//   node tests/ui/screenshots.mjs MIXTURE_BIN [IMG_DIR (default docs/img)] [WORK_DIR]
//
// record_fc_easy.png   the record page mid-round on fc_easy, a robot selected, actions chosen
// record_with_comm.png pp_easy --with-comm: the message palette, a message and an action chosen
// round_over.png       a pp_easy round's result
// watch_attention.png  `mixture watch` of a tiny bc_dc checkpoint: attention lines, message strips
//
// The rounds are played with the heuristic's actions (`demos generate`, the same seeds as the
// record rounds), pressed as keys. 1000x700 viewport; every PNG is checked to be <= 150 KB.
// Every process inherits the caller's environment (CYCLONEDDS_URI included); servers started
// here are stopped on every exit path.
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import {fileURLToPath} from 'node:url';
import {
  exportJson, fail, hasExited, installCleanup, launchBrowser, openTab, pageState, runMain, runOk, setBin,
  signalServer, sleep, spawnServer, view, waitForView,
} from './browser_util.mjs';

const HERE = path.dirname(fileURLToPath(import.meta.url));
const BIN = process.argv[2] || process.env.MIXTURE_BIN;
const IMG = path.resolve(process.argv[3] || path.join(HERE, '..', '..', 'docs', 'img'));
const WORK = path.resolve(process.argv[4] || fs.mkdtempSync(path.join(os.tmpdir(), 'mixture-shots-')));
const MAX_BYTES = 150 * 1024;
const KEYS = ['ArrowUp', 'ArrowRight', 'ArrowDown', 'ArrowLeft', 'Space', 'KeyE'];

installCleanup({quietSignals: true});
setBin(BIN);

// `mixture <cmd> <args> --port 0` (the page compiled into the binary, MIXTURE_UI_ASSETS or not),
// its output in WORK/<n>_<cmd>.log: resolves {url, proc} once it prints its URL.
let servers = 0;
const serve = (cmd, args) => spawnServer([cmd, ...args, '--port', '0'], path.join(WORK, `${++servers}_${cmd}.log`),
  {assets: ''});

async function stop(srv) {
  if (hasExited(srv)) return;
  if (await signalServer(srv, 'SIGINT', 10000) !== null) return;
  srv.proc.kill('SIGKILL');
  await srv.proc.exited;
}

async function open(url) {
  const page = await openTab(url, {width: 1000, height: 700});
  await waitForView(page);
  return page;
}

async function waitFor(page, fn, arg, what) {
  await page.waitForFunction(`(${fn})(window.mixtureView.state, ${JSON.stringify(arg)})`, {polling: 15, timeout: 15000})
    .catch(() => fail(`timed out waiting for ${what}`));
  return pageState(page);
}

async function shot(page, name) {
  await page.mouse.move(999, 699);   // no hover highlight
  await sleep(250);                  // the next poll has drawn the newest state
  const file = path.join(IMG, name);
  await page.screenshot({path: file});
  const bytes = fs.statSync(file).size;
  if (bytes > MAX_BYTES) fail(`${file} is ${bytes} bytes (> ${MAX_BYTES})`);
  console.log(`wrote ${file} (${(bytes / 1024).toFixed(0)} KB)`);
}

// One team step by keys: number key to select each robot, then its action's key.
async function playStep(page, actions) {
  const before = await page.evaluate(() => window.mixtureView.state.step);
  for (let i = 0; i < actions.length; i++) {
    await page.keyboard.press(`Digit${i + 1}`);
    await page.keyboard.press(KEYS[actions[i]]);
  }
  return waitFor(page, (s, t) => s.step > t || s.status !== 'playing', before, `the step after ${before}`);
}

async function heuristicEpisode(env, seed) {
  const file = path.join(WORK, `${env}_${seed}.demo`);
  await runOk(['demos', 'generate', '--env', env, '--steps', '100', '--seed', String(seed), '--out', file], 'demos generate');
  return (await exportJson(file)).episodes[0];
}

// `mixture record <args>`, its page open, the first round started by `start` (Enter by default).
async function recordRound(args, start = (page) => page.keyboard.press('Enter')) {
  const srv = await serve('record', args);
  const page = await open(srv.url);
  await start(page);
  await waitFor(page, (s) => s.status === 'playing', null, 'playing');
  return {srv, page};
}

// The screenshot `name`, then the page closed and the server stopped.
async function finish(srv, page, name) {
  await shot(page, name);
  await page.close();
  await stop(srv);
}

async function recordFcEasy() {
  const ep = await heuristicEpisode('fc_easy', 3);
  const {srv, page} = await recordRound(['--env', 'fc_easy', '--episodes', '2', '--seed', '3', '--out', path.join(WORK, 'fc.demo')]);
  const steps = Math.min(3, ep.length - 1);
  for (let t = 0; t < steps; t++) await playStep(page, ep.actions[t]);
  // the next step half chosen: robot 1's action, robot 2 selected
  await page.keyboard.press('Digit1');
  await page.keyboard.press(KEYS[ep.actions[steps][0]]);
  await waitFor(page, (s) => s.robots[0].action >= 0, null, 'robot 1\'s action in the state');
  await finish(srv, page, 'record_fc_easy.png');
}

async function recordWithComm() {
  const {srv, page} = await recordRound(['--env', 'pp_easy', '--episodes', '1', '--seed', '5', '--with-comm',
    '--out', path.join(WORK, 'comm.demo')], (p) => p.click('#start-btn'));
  // one whole step (messages C, A, B), then robot 1's message H and action, robot 2's message K
  const msgs = [2, 0, 1];
  for (let i = 0; i < 3; i++) {
    await page.keyboard.press(`Digit${i + 1}`);
    await page.click(`#palette button[data-message="${msgs[i]}"]`);
    await page.keyboard.press(KEYS[[1, 2, 4][i]]);
  }
  await waitFor(page, (s) => s.step === 1, null, 'step 1');
  await page.keyboard.press('Digit1');
  await page.click('#palette button[data-message="7"]');
  await page.keyboard.press('ArrowDown');
  await page.click('#palette button[data-message="10"]');
  await waitFor(page, (s) => s.robots[1].message === 10, null, 'robot 2\'s message in the state');
  await finish(srv, page, 'record_with_comm.png');
}

async function roundOver() {
  const ep = await heuristicEpisode('pp_easy', 4);
  const {srv, page} = await recordRound(['--env', 'pp_easy', '--episodes', '3', '--seed', '4', '--out', path.join(WORK, 'pp.demo')]);
  let s = null;
  for (const acts of ep.actions) s = await playStep(page, acts);
  if (s.status !== 'round_over') fail(`the heuristic episode did not end the round (${s.status})`);
  await finish(srv, page, 'round_over.png');
}

async function watchAttention() {
  const run = path.join(WORK, 'RUN');
  fs.rmSync(run, {recursive: true, force: true});
  await runOk(['train', '--inprocess', '--preset', 'pp_easy', '--method', 'bc_dc', '--iterations', '2', '--out', run, '--quiet'],
    'train');
  const srv = await serve('watch', ['--checkpoint', path.join(run, 'best'), '--episodes', '3', '--paused']);
  const page = await open(srv.url);
  // step until the robots stand on distinct cells with attention lines between them
  for (let k = 0; k < 40; k++) {
    const before = await page.evaluate(() => window.mixtureView.state.version);
    await page.click('#step-btn');
    const s = await waitFor(page, (st, v) => st.version > v, before, 'a new frame');
    const v = await view(page);
    const cells = new Set(s.robots.map((r) => `${r.x},${r.y}`));
    if (s.step >= 2 && cells.size === s.robots.length && (v.attentionLines || []).length >= 3) break;
    if (s.status === 'finished') fail('no frame with the robots apart and attention lines');
  }
  await finish(srv, page, 'watch_attention.png');
}

async function main() {
  if (!BIN || !fs.existsSync(BIN)) fail('usage: node screenshots.mjs MIXTURE_BIN [IMG_DIR] [WORK_DIR]');
  fs.mkdirSync(IMG, {recursive: true});
  fs.mkdirSync(WORK, {recursive: true});
  await launchBrowser('mixture-shots-chromium-');
  await recordFcEasy();
  await recordWithComm();
  await roundOver();
  await watchAttention();
}

await runMain(main, {stacks: false});
