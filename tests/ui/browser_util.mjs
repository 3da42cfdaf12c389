// Helpers shared by the real-browser tests of the mixture pages (record_test.mjs, watch_test.mjs,
// study_test.mjs) and screenshots.mjs: check lines, the processes started (stopped on every exit
// path), running the mixture binary, its servers (`... --port 0`, the printed http:// URL, the
// MIXTURE_UI_ASSETS proxy), headless Debian chromium through puppeteer-core, screenshots.
//
// Environment read here: CHROMIUM (default /usr/bin/chromium), MIXTURE_UI_ASSETS (a directory
// such as ui/assets: the browser then loads the pages from there through a local proxy that
// forwards the API to the server).
import {spawn, execFile} from 'node:child_process';
import http from 'node:http';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import puppeteer from 'puppeteer-core';

export const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';
export const ASSETS = process.env.MIXTURE_UI_ASSETS ? path.resolve(process.env.MIXTURE_UI_ASSETS) : '';
export const CHROME_FLAGS = [
  '--headless=new', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
  '--disable-background-networking', '--disable-component-update', '--disable-sync',
];

// ------------------------------------------------------------------ check lines

export class Failure extends Error {}
export function fail(msg) { throw new Failure(msg); }
export function ok(msg) { console.log(`ok   ${msg}`); }
export function check(cond, msg, detail) {
  if (!cond) fail(`${msg}${detail !== undefined ? `: ${typeof detail === 'string' ? detail : JSON.stringify(detail)}` : ''}`);
  ok(msg);
}
export const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// ------------------------------------------------------------------ processes

const children = new Set();
const tempDirs = [];
let browser = null;
let bin = null;

// The mixture binary that run / runOk / spawnServer start.
export function setBin(file) { bin = file; }

// A directory removed when the process exits (whatever the path).
export function removeOnExit(dir) { tempDirs.push(dir); return dir; }

export function killAll(signal) {
  for (const c of children) {
    try { c.kill(signal); } catch (_) { /* gone */ }
  }
}

// On exit: every child still running is killed and the temporary directories are removed.
// SIGINT / SIGTERM / SIGHUP exit with 2, after a "FAIL interrupted by SIG..." line unless
// {quietSignals: true}.
export function installCleanup({quietSignals = false} = {}) {
  process.on('exit', () => {
    killAll('SIGKILL');
    for (const d of tempDirs) fs.rmSync(d, {recursive: true, force: true});
  });
  for (const sig of ['SIGINT', 'SIGTERM', 'SIGHUP']) {
    process.on(sig, () => {
      if (!quietSignals) console.log(`FAIL interrupted by ${sig}`);
      process.exit(2);
    });
  }
}

// `mixture <args>`: resolves {code, err, stdout, stderr} (never rejects).
export function run(args, {timeoutMs = 120000, maxBuffer = 512 << 20} = {}) {
  return new Promise((resolve) => {
    const child = execFile(bin, args, {env: process.env, timeout: timeoutMs, maxBuffer},
      (err, stdout, stderr) => {
        children.delete(child);
        resolve({code: err ? (err.code ?? 1) : 0, err, stdout, stderr});
      });
    children.add(child);
  });
}

// `mixture <args>` that must exit 0; resolves its stdout.
export async function runOk(args, what) {
  const r = await run(args);
  if (r.code !== 0) {
    fail(`${what}: \`mixture ${args.join(' ')}\` exited ${r.code}: ${(r.stderr || r.stdout).trim().slice(0, 2000)}`);
  }
  return r.stdout;
}

// `mixture demos export FILE <extra>` parsed as JSON.
export async function exportJson(file, extra = []) {
  const out = await runOk(['demos', 'export', file, ...extra], `export ${path.basename(file)}`);
  try {
    return JSON.parse(out);
  } catch (e) {
    fail(`demos export ${[file, ...extra].join(' ')} did not print JSON (${e.message}): ${out.slice(0, 300)}`);
  }
  return null;
}

// The launch secret of each server origin spawnServer saw (record, watch; '' for study).
const secrets = new Map();
// Headers for a script's own request to a server at `url`: JSON, and its launch secret.
export function apiHeaders(url) {
  return {'Content-Type': 'application/json', 'X-Mixture-Secret': secrets.get(new URL(url).origin) || ''};
}

// Starts `mixture <args>` (a server given --port 0) with its stdout and stderr in `logPath`;
// resolves {url, serverUrl, proc, logPath} once it prints "serving http://...": serverUrl is the
// server's own URL, url the one to open (the MIXTURE_UI_ASSETS proxy's when `assets` is set).
// proc.exited resolves {code, sig} when it exits. `rootPage`: the page the proxy serves for "/".
export function spawnServer(args, logPath, {assets = ASSETS, rootPage = 'index.html'} = {}) {
  const log = fs.createWriteStream(logPath);
  log.write(`$ mixture ${args.join(' ')}\n`);
  const proc = spawn(bin, args, {env: process.env, stdio: ['ignore', 'pipe', 'pipe']});
  children.add(proc);
  proc.exited = new Promise((resolve) => proc.on('exit', (code, sig) => {
    children.delete(proc);
    log.write(`[exit code ${code} signal ${sig}]\n`);
    resolve({code, sig});
  }));
  proc.stderr.on('data', (d) => log.write(d));
  return new Promise((resolve, reject) => {
    let buf = '';
    let found = false;
    const timer = setTimeout(() => {
      if (!found) reject(new Failure(`mixture ${args.join(' ')} printed no http:// URL within 30 s (log ${logPath})`));
    }, 30000);
    proc.stdout.on('data', (d) => {
      log.write(d);
      if (found) return;
      buf += d.toString();
      const m = buf.match(/serving (http:\/\/[^\s'"]+)/);
      if (!m) return;
      found = true;
      clearTimeout(timer);
      // record and watch print their launch secret in the URL (?secret=...): kept per origin,
      // openTab adds it to the first page load and apiHeaders() to a script's requests.
      const printed = new URL(m[1]);
      const url = `${printed.origin}/`;
      const secret = printed.searchParams.get('secret') || '';
      secrets.set(printed.origin, secret);
      const done = (u) => {
        if (u !== url) secrets.set(new URL(u).origin, secret);
        resolve({url: u, serverUrl: url, secret, proc, logPath});
      };
      if (assets) startAssetProxy(url, assets, rootPage, secret).then(done); else done(url);
    });
    proc.on('exit', (code) => {
      if (!found) {
        clearTimeout(timer);
        reject(new Failure(`mixture ${args.join(' ')} exited ${code} before printing its URL (log ${logPath}): ` +
          fs.readFileSync(logPath, 'utf8').slice(-1500)));
      }
    });
  });
}

// MIXTURE_UI_ASSETS: a proxy serving the pages from `assets` (by last path segment; "/" ->
// rootPage, another path ending in "/" -> index.html) and every path with /api/ from the server
// at `url`.
function startAssetProxy(url, assets, rootPage, secret) {
  const target = new URL(url);
  const types = {html: 'text/html; charset=utf-8', js: 'text/javascript; charset=utf-8', css: 'text/css; charset=utf-8'};
  const server = http.createServer((req, res) => {
    const p = req.url.split('?')[0];
    if (req.method === 'GET' && !p.includes('/api/')) {
      const last = p.slice(p.lastIndexOf('/') + 1);
      const f = last || (p === '/' ? rootPage : 'index.html');
      const file = path.join(assets, path.basename(f));
      if (!fs.existsSync(file)) { res.writeHead(404); res.end('{"error": "no such page"}'); return; }
      res.writeHead(200, {'Content-Type': types[f.split('.').pop()] || 'application/octet-stream',
        'Content-Security-Policy': "default-src 'self'; img-src 'self' data:; style-src 'self'"});
      res.end(fs.readFileSync(file));
      return;
    }
    // As the page's own origin would send them: the server checks Host and Origin.
    const headers = {...req.headers, host: target.host};
    if (headers.origin) headers.origin = target.origin;
    if (secret) headers['x-mixture-secret'] = secret;
    const fwd = http.request({host: target.hostname, port: target.port, path: req.url, method: req.method,
      headers}, (up) => { res.writeHead(up.statusCode, up.headers); up.pipe(res); });
    fwd.on('error', (e) => { res.writeHead(502); res.end(JSON.stringify({error: `proxy: ${e.message}`})); });
    req.pipe(fwd);
  });
  return new Promise((resolve) => server.listen(0, '127.0.0.1', () => {
    server.unref();
    resolve(`http://127.0.0.1:${server.address().port}/`);
  }));
}

export const hasExited = (srv) => srv.proc.exitCode !== null || srv.proc.signalCode !== null;

// Sends `signal` to the server; resolves its {code, sig}, or null when it still runs after `ms`.
export function signalServer(srv, signal, ms) {
  srv.proc.kill(signal);
  return Promise.race([srv.proc.exited, sleep(ms).then(() => null)]);
}

// Stops a server the way a person would (Ctrl-C), waiting for it to finish writing; SIGTERM
// after 10 s, SIGKILL (and a failure) after 5 s more.
export async function stopServer(srv) {
  if (hasExited(srv)) return;
  let r = await signalServer(srv, 'SIGINT', 10000);
  if (r === null) r = await signalServer(srv, 'SIGTERM', 5000);
  if (r === null) { srv.proc.kill('SIGKILL'); await srv.proc.exited; fail(`server ignored SIGINT and SIGTERM (log ${srv.logPath})`); }
}

// ------------------------------------------------------------------ the browser

// Headless chromium with a fresh user-data-dir (named `prefix`..., removed on exit).
export async function launchBrowser(prefix) {
  const userDataDir = removeOnExit(fs.mkdtempSync(path.join(os.tmpdir(), prefix)));
  browser = await puppeteer.launch({
    executablePath: CHROMIUM,
    headless: true,
    args: [...CHROME_FLAGS, `--user-data-dir=${userDataDir}`],
  });
  return browser;
}

// A new tab of `viewport` size at `url`; its script errors (and console errors other than
// "Failed to load resource", 4xx answers) collect in page.pageErrors. GET url must answer 200.
export async function openTab(url, viewport) {
  const page = await browser.newPage();
  await page.setViewport(viewport);
  page.pageErrors = [];
  page.on('pageerror', (e) => page.pageErrors.push(String(e)));
  page.on('console', (m) => {
    if (m.type() === 'error' && !/^Failed to load resource/.test(m.text())) page.pageErrors.push(`console: ${m.text()}`);
  });
  const u = new URL(url);
  if (secrets.get(u.origin) && !u.search) u.search = `?secret=${secrets.get(u.origin)}`;
  const resp = await page.goto(u.href, {waitUntil: 'load'});
  if (!resp || resp.status() !== 200) fail(`GET ${url} answered ${resp && resp.status()}`);
  return page;
}

// The record / watch page's window.mixtureView and its state.
export const view = (page) => page.evaluate(() => window.mixtureView);
export const pageState = (page) => page.evaluate(() => window.mixtureView.state);

// Waits for the record / watch page's first state.
export async function waitForView(page) {
  await page.waitForFunction(() => window.mixtureView && window.mixtureView.state, {timeout: 10000})
    .catch(() => fail('the page never got a state from GET /api/state'));
}

// Waits until fn(state, arg) holds on the record / watch page; resolves the state. On a timeout
// fails with summary(state) and the page's #error line.
export async function waitForState(page, fn, arg, what, {timeout = 15000, polling = 15, summary = (s) => s} = {}) {
  try {
    await page.waitForFunction(`(${fn})(window.mixtureView && window.mixtureView.state, ${JSON.stringify(arg)})`,
      {polling, timeout});
  } catch (e) {
    const s = await pageState(page).catch(() => null);
    const short = s && summary(s);
    const err = await page.$eval('#error', (el) => el.textContent).catch(() => '');
    fail(`timed out waiting for ${what}; page state ${JSON.stringify(short)}; #error "${err}"`);
  }
  return pageState(page);
}

// A PNG of the page at `file`, logged as "ok   screenshot <shown>".
export async function saveScreenshot(page, file, {fullPage = false, shown = path.relative(process.cwd(), file)} = {}) {
  await page.screenshot({path: file, fullPage});
  ok(`screenshot ${shown}`);
}

// Runs main() and exits: 0, or 1 after a "FAIL ..." line (the stack of an error that is no
// Failure, unless {stacks: false}) and a screenshot of the failing page at failureShot (when
// set, with fullPage). The processes started are killed and the browser closed either way.
export async function runMain(main, {failureShot = null, fullPage = false, stacks = true} = {}) {
  let exitCode = 0;
  try {
    await main();
  } catch (e) {
    exitCode = 1;
    console.log(`FAIL ${e instanceof Failure || !stacks ? e.message : (e && e.stack) || e}`);
    if (browser && failureShot) {
      try {
        const pages = await browser.pages();
        const p = pages[pages.length - 1];
        if (p && p.url().startsWith('http')) {
          await p.screenshot({path: failureShot, fullPage});
          console.log(`     screenshot of the failing page: ${failureShot}`);
        }
      } catch (_) { /* best effort */ }
    }
  } finally {
    killAll('SIGKILL');
    if (browser) await browser.close().catch(() => {});
  }
  process.exit(exitCode);
}
