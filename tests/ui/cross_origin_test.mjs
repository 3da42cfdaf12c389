// A page of another origin, opened in the same headless Chromium, tries every API call of the
// three page servers (record, watch, study serve) the ways a page can without their consent —
// `no-cors` text/plain POSTs, form posts, JSON POSTs (preflighted), reads, framing — and
// changes nothing (docs/security.md, "Browser servers"). Then, from a script: a request naming
// another Host (DNS rebinding) and one without record's launch secret are refused with 403 and a
// reason, while the server's own page works.
//
//   node tests/ui/cross_origin_test.mjs MIXTURE_BIN OUT_DIR
import fs from 'node:fs';
import http from 'node:http';
import net from 'node:net';
import path from 'node:path';
import {
  apiHeaders, check, fail, installCleanup, launchBrowser, ok, openTab, run, runMain, runOk, setBin, sleep,
  spawnServer, stopServer, waitForView,
} from './browser_util.mjs';

const BIN = process.argv[2] || process.env.MIXTURE_BIN;
const OUT = path.resolve(process.argv[3] || 'out_cross_origin');
installCleanup();
setBin(BIN);

// The attacker's page: for each target API, every kind of request a page may send on its own.
function evilPage(targets) {
  return `<!doctype html><html><body><h1>a page of another origin</h1><script>
const targets = ${JSON.stringify(targets)};
window.done = (async () => {
  const tried = [];
  for (const t of targets) {
    for (const p of t.posts) {
      const body = JSON.stringify(p.body);
      try { await fetch(t.base + p.path, {method: 'POST', mode: 'no-cors', headers: {'Content-Type': 'text/plain'}, body}); tried.push('no-cors ' + p.path); } catch (e) { tried.push('no-cors threw ' + p.path); }
      try { await fetch(t.base + p.path, {method: 'POST', headers: {'Content-Type': 'application/json'}, body}); tried.push('cors json ' + p.path); } catch (e) { tried.push('cors json refused ' + p.path); }
      const f = document.createElement('form');
      f.method = 'POST'; f.action = t.base + p.path; f.target = 'sink'; f.enctype = 'text/plain';
      const i = document.createElement('input'); i.name = body.slice(0, -1) + ', "x": "'; i.value = '"}';
      f.appendChild(i); document.body.appendChild(f); f.submit();
      await new Promise((r) => setTimeout(r, 150));
    }
    for (const g of t.gets) {
      try { const r = await fetch(t.base + g); tried.push('read ' + g + ' ' + (await r.text()).slice(0, 40)); } catch (e) { tried.push('read refused ' + g); }
    }
    const fr = document.createElement('iframe'); fr.src = t.base; document.body.appendChild(fr);
  }
  return tried;
})();
</script><iframe name="sink"></iframe></body></html>`;
}

function serveEvil(html) {
  const server = http.createServer((req, res) => { res.writeHead(200, {'Content-Type': 'text/html'}); res.end(html); });
  return new Promise((resolve) => server.listen(0, '127.0.0.1', () => { server.unref(); resolve({server, url: `http://127.0.0.1:${server.address().port}/`}); }));
}

// A raw request from a script, with the headers it is given (Host included).
function raw(url, {method = 'GET', headers = {}, body = ''} = {}) {
  const u = new URL(url);
  return new Promise((resolve, reject) => {
    const req = http.request({host: u.hostname, port: u.port, path: u.pathname + u.search, method, headers,
      setHost: !('Host' in headers)}, (res) => {
      let text = '';
      res.on('data', (d) => { text += d; });
      res.on('end', () => resolve({status: res.statusCode, text}));
    });
    req.on('error', reject);
    req.end(body);
  });
}

const digest = (file) => (fs.existsSync(file) ? fs.readFileSync(file).toString('base64') : 'absent');
const listDir = (dir) => (fs.existsSync(dir) ? fs.readdirSync(dir).sort().join(',') : '');

async function main() {
  fs.rmSync(OUT, {recursive: true, force: true});
  fs.mkdirSync(OUT, {recursive: true});
  const demo = path.join(OUT, 'watch.demo');
  await runOk(['demos', 'generate', '--env', 'pp_easy', '--steps', '200', '--out', demo], 'demos generate');
  const recFile = path.join(OUT, 'rec.demo');
  const study = path.join(OUT, 'study');
  const record = await spawnServer(['record', '--env', 'pp_easy', '--out', recFile, '--port', '0'], path.join(OUT, 'record.log'), {assets: ''});
  const watch = await spawnServer(['watch', '--demos', demo, '--paused', '--port', '0'], path.join(OUT, 'watch.log'), {assets: ''});
  const codes = (await runOk(['study', 'codes', '--dir', study, '--count', '2'], 'study codes')).trim().split('\n')
    .map((l) => l.split('\t'));
  check(codes.length === 2 && codes[0][0] === 'p001' && /^[a-z2-9]{4}-[a-z2-9]{4}$/.test(codes[0][1]),
    'study codes issues p001 and p002 with their codes', codes);
  const studySrv = await spawnServer(['study', 'serve', '--protocol', path.resolve('configs/study_test.pbtxt'), '--dir', study,
    '--port', '0'], path.join(OUT, 'study.log'), {assets: '', rootPage: 'study.html'});
  check(/^[0-9a-f]{32}$/.test(record.secret) && /^[0-9a-f]{32}$/.test(watch.secret),
    'record and watch print a URL with a per-launch secret', [record.secret, watch.secret]);

  const state = async (srv) => JSON.parse((await raw(`${srv.url}api/state`, {headers: apiHeaders(srv.url)})).text);
  const before = {rec: await state(record), watch: await state(watch), recFile: digest(recFile), study: listDir(path.join(study, 'participants'))};

  const targets = [
    {base: record.url, posts: [{path: 'api/start', body: {}}, {path: 'api/action', body: {robot: 0, action: 1}},
      {path: 'api/message', body: {robot: 0, message: 1}}, {path: 'api/next', body: {}}], gets: ['api/state']},
    {base: watch.url, posts: [{path: 'api/control', body: {command: 'play'}}, {path: 'api/control', body: {command: 'step'}}], gets: ['api/state']},
    {base: studySrv.url, posts: [{path: 'api/join', body: {id: 'evil01'}}, {path: 'api/join', body: {}}], gets: ['api/study']},
  ];
  const evil = await serveEvil(evilPage(targets));
  await launchBrowser('mixture-cross-origin-');
  // The person's own tabs first (their cookies are in this browser, as in the attack).
  const own = await openTab(record.url, {width: 900, height: 700});
  await waitForView(own);
  ok('record\'s own page opens with the printed URL');
  const page = await openTab(evil.url, {width: 900, height: 700});
  const tried = await page.evaluate(() => window.done);
  await sleep(1500);
  ok(`the other origin's page sent ${tried.length} requests`);
  check(!tried.some((t) => t.startsWith('read ') && t.includes('"')), 'no reply was readable by the other origin', tried);

  const after = {rec: await state(record), watch: await state(watch), recFile: digest(recFile), study: listDir(path.join(study, 'participants'))};
  check(after.rec.version === before.rec.version && after.rec.status === before.rec.status,
    'record: state unchanged (no round started, no action)', {before: before.rec.status, after: after.rec.status});
  check(after.recFile === before.recFile, 'record: the demonstration file is unchanged');
  check(after.watch.version === before.watch.version && after.watch.playing === before.watch.playing && after.watch.step === before.watch.step,
    'watch: state unchanged (not played, not stepped)');
  check(after.study === before.study, 'study: no participant was created', after.study);

  // Scripts: DNS rebinding (another Host), no secret, wrong Content-Type, foreign Origin.
  const port = new URL(record.url).port;
  let r = await raw(`${record.url}api/state`, {headers: {Host: `rebind.example:${port}`, 'X-Mixture-Secret': record.secret}});
  check(r.status === 403 && /Host/.test(r.text), 'record: another Host header is refused (403, says why)', r);
  r = await raw(`${record.url}api/state`);
  check(r.status === 403 && /secret/.test(r.text), 'record: a request without the launch secret is refused (403)', r);
  r = await raw(`${watch.url}api/state`);
  check(r.status === 403 && /secret/.test(r.text), 'watch: a request without the launch secret is refused (403)', r);
  r = await raw(`${record.url}api/start`, {method: 'POST', body: '{}', headers: {'Content-Type': 'text/plain', 'X-Mixture-Secret': record.secret}});
  check(r.status === 403 && /Content-Type/.test(r.text), 'record: a text/plain POST is refused (403)', r);
  r = await raw(`${studySrv.url}api/join`, {method: 'POST', body: '{}', headers: {'Content-Type': 'application/json', Origin: evil.url.slice(0, -1)}});
  check(r.status === 403 && /origin/.test(r.text), 'study: a join from another Origin is refused (403)', r);
  const head = await new Promise((resolve) => http.get(`${record.url}?secret=${record.secret}`, (res) => { res.resume(); resolve(res.headers); }));
  check(/frame-ancestors 'none'/.test(head['content-security-policy'] || '') && head['x-frame-options'] === 'DENY',
    'record: frame-ancestors \'none\' and X-Frame-Options DENY', head);
  check(/mixture_secret_\d+=[0-9a-f]{32}; Path=\/; HttpOnly; SameSite=Strict/.test(String(head['set-cookie'])),
    'record: ?secret= sets an HttpOnly SameSite=Strict cookie', head['set-cookie']);
  // Slow clients (issue 30 §2): 16 connections that send half a request line and wait hold no
  // participant up: the study's own request is answered at once.
  const slow = [];
  const su = new URL(studySrv.url);
  for (let i = 0; i < 16; ++i) {
    const sock = net.connect(Number(su.port), su.hostname);
    sock.on('error', () => {});
    sock.write('GET /api/study HTTP/1.1\r\nHost: ');
    slow.push(sock);
  }
  await sleep(300);
  const t0 = Date.now();
  r = await raw(`${studySrv.url}api/study`);
  const waited = Date.now() - t0;
  check(r.status === 200 && waited < 2000, `study: 16 slow connections do not stall a participant (answered in ${waited} ms)`, r);
  for (const sock of slow) sock.destroy();

  // The participant's own page: joins with the code on the slip (typed as a person might).
  const sp = await openTab(studySrv.url, {width: 900, height: 700});
  await sp.waitForSelector('#join-id', {visible: true});
  const label = await sp.$eval('#join-label', (e) => e.textContent);
  check(label === 'Participant code' && await sp.$eval('#assign-btn', (e) => e.hidden),
    'study page asks for the participant code (no "assign me an id")', label);
  await sp.type('#join-id', codes[1][1].toUpperCase().replace('-', ' '));
  await sp.click('#join-btn');
  await sp.waitForFunction(() => document.querySelector('#join-screen').hidden, {timeout: 10000});
  const joined = await sp.evaluate(() => JSON.parse(Object.values(sessionStorage)[0] || 'null'));
  check(joined && joined.id === 'p002', 'the participant joined as p002 with their code', joined);
  check(listDir(path.join(study, 'participants')) === 'p002', 'only p002 exists in the study', listDir(path.join(study, 'participants')));
  for (const srv of [record, watch, studySrv]) await stopServer(srv);
  ok('cross-origin: every attempt refused, nothing changed');
}

runMain(main, {failureShot: null});
