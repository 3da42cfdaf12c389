// Live demonstrations from the record page into a running distributed training (issue: human
// demonstrations §2), through the page's own HTTP API (no browser needed for this part):
//   1. `mixture train` (distributed: replay, learner, actors, eval over DDS on loopback) starts on a
//      small heuristic demo file;
//   2. `mixture record --run-id` serves the page; two rounds are played by posting the expert's
//      actions robot by robot;
//   3. the learner's published metrics show the two live episodes in its expert set without a
//      restart, and RUN/expert.demo holds them.
//
//   node tests/ui/live_record_test.mjs MIXTURE_BIN OUT_DIR
// Every process inherits CYCLONEDDS_URI from the caller. Prints one line per check; exits non-zero
// on the first failure; kills what it started on every exit path.
import {spawn, execFile} from 'node:child_process';
import fs from 'node:fs';
import path from 'node:path';

const BIN = process.argv[2];
const OUT = path.resolve(process.argv[3] || 'live_out');
const RUN_ID = `live${process.pid}`;
const children = [];

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
async function fail(msg) {
  console.log(`FAIL ${msg}`);
  await shutdown();
  process.exit(1);
}
function ok(msg) { console.log(`ok   ${msg}`); }
// SIGTERM first (train stops and reaps its role processes), SIGKILL after 15 s.
async function shutdown() {
  const alive = () => children.filter((c) => c.exitCode === null && c.signalCode === null);
  for (const c of alive()) c.kill('SIGTERM');
  for (let i = 0; i < 150 && alive().length > 0; ++i) await sleep(100);
  for (const c of alive()) c.kill('SIGKILL');
}
process.on('exit', () => { for (const c of children) if (c.exitCode === null) c.kill('SIGKILL'); });
process.on('SIGINT', async () => { await shutdown(); process.exit(130); });

function run(args) {
  return new Promise((resolve) => {
    execFile(BIN, args, {maxBuffer: 64 << 20}, (err, stdout, stderr) => {
      resolve({code: err ? (err.code ?? 1) : 0, stdout, stderr});
    });
  });
}
async function runOk(args) {
  const r = await run(args);
  if (r.code !== 0) await fail(`mixture ${args.join(' ')}: exit ${r.code}: ${r.stderr.trim().split('\n').pop()}`);
  return r.stdout;
}

function start(args, name) {
  const log = fs.openSync(path.join(OUT, `${name}.log`), 'w');
  const child = spawn(BIN, args, {stdio: ['ignore', 'pipe', log]});
  children.push(child);
  let out = '';
  child.stdout.on('data', (d) => { out += d; fs.appendFileSync(path.join(OUT, `${name}.out`), d); });
  return {child, output: () => out};
}

// The learner's metrics (one `top --once --json` snapshot), or null when it has not reported.
async function learnerMetrics() {
  const r = await run(['top', '--run-id', RUN_ID, '--once', '--json', '--wait', '1.5']);
  if (r.code !== 0) return null;
  try {
    const all = JSON.parse(r.stdout);
    for (const [source, m] of Object.entries(all)) if (source.startsWith('learner')) return m;
  } catch (e) { /* partial output */ }
  return null;
}

async function waitFor(what, pred, seconds) {
  const end = Date.now() + seconds * 1000;
  let last = null;
  while (Date.now() < end) {
    last = await learnerMetrics();
    if (last && pred(last)) return last;
    await sleep(300);
  }
  await fail(`${what} within ${seconds} s (last learner metrics: ${JSON.stringify(last)})`);
}

// record's per-launch secret (from the URL it printed) goes with every request.
let secret = '';
async function post(url, verb, body) {
  const r = await fetch(`${url}api/${verb}`, {method: 'POST', body: JSON.stringify(body),
    headers: {'Content-Type': 'application/json', 'X-Mixture-Secret': secret}});
  const j = await r.json();
  if (r.status !== 200) await fail(`POST ${verb} ${JSON.stringify(body)}: ${r.status} ${j.error}`);
  return j;
}

async function main() {
  if (!BIN) await fail('usage: live_record_test.mjs MIXTURE_BIN OUT_DIR');
  fs.rmSync(OUT, {recursive: true, force: true});
  fs.mkdirSync(OUT, {recursive: true});
  const initial = path.join(OUT, 'initial.demo');
  const heur = path.join(OUT, 'heur.demo');
  await runOk(['demos', 'generate', '--env', 'pp_easy', '--steps', '150', '--seed', '1', '--out', initial]);
  await runOk(['demos', 'generate', '--env', 'pp_easy', '--steps', '40', '--seed', '7', '--out', heur]);
  const initialEpisodes = JSON.parse(await runOk(['demos', 'inspect', initial, '--json'])).episodes;
  const expert = JSON.parse(await runOk(['demos', 'export', heur])).episodes;
  ok(`initial demo file: ${initialEpisodes} episodes; expert keys for 2 rounds`);

  const config = path.join(OUT, 'config.pbtxt');
  fs.writeFileSync(config, `preset: "pp_easy"\nmethod: "mixture"\niterations: 2000\ndemo_file: "${initial}"\n`);
  const runDir = path.join(OUT, 'run');
  start(['train', '--config', config, '--out', runDir, '--run-id', RUN_ID, '--actors', '1',
         '--update-threads', '1', '--quiet'], 'train');
  const before = await waitFor('the learner reports its expert set',
    (m) => m.expert_episodes === initialEpisodes && m.iteration >= 1, 120);
  ok(`learner at iteration ${before.iteration} with ${before.expert_episodes} expert episodes`);

  const rec = path.join(OUT, 'rec.demo');
  const srv = start(['record', '--env', 'pp_easy', '--seed', '7', '--episodes', '2', '--out', rec,
                     '--port', '0', '--run-id', RUN_ID], 'record');
  let url = null;
  for (let i = 0; i < 200 && !url; ++i) {
    const m = srv.output().match(/(http:\/\/[0-9.:]+\/)\?secret=([0-9a-f]{32})/);
    if (m) [url, secret] = [m[1], m[2]];
    else await sleep(50);
  }
  if (!url) await fail('record printed no URL');
  ok(`record serving at ${url}`);
  for (let k = 0; k < 2; ++k) {
    await post(url, 'start', {});
    for (const step of expert[k].actions) {
      for (const [robot, action] of step.entries()) await post(url, 'action', {robot, action});
    }
    const s = await (await fetch(`${url}api/state`, {headers: {'X-Mixture-Secret': secret}})).json();
    if (s.status !== 'round_over') await fail(`round ${k}: status ${s.status} after the expert's actions`);
    if (k === 0) await post(url, 'next', {});
  }
  ok('two rounds played through the page API');

  const after = await waitFor('the learner takes the two live episodes without a restart',
    (m) => m.expert_episodes === initialEpisodes + 2 && m.live_episodes >= 2, 120);
  ok(`learner at iteration ${after.iteration}: ${after.expert_episodes} expert episodes, ` +
     `${after.live_episodes} live (was ${before.expert_episodes} at iteration ${before.iteration})`);
  if (!(after.iteration > before.iteration)) await fail('the learner did not keep training');

  const persisted = path.join(runDir, 'expert.demo');
  const end = Date.now() + 30000;
  let n = 0;
  while (Date.now() < end) {
    if (fs.existsSync(persisted)) {
      const r = await run(['demos', 'inspect', persisted, '--json']);
      if (r.code === 0) n = JSON.parse(r.stdout).episodes;
      if (n === initialEpisodes + 2) break;
    }
    await sleep(300);
  }
  if (n !== initialEpisodes + 2) await fail(`${persisted} holds ${n} episodes, want ${initialEpisodes + 2}`);
  ok(`${persisted}: ${n} episodes`);
  await shutdown();
  console.log('PASS live_record_test');
}

main().catch(async (e) => { await fail(e.stack || String(e)); });
