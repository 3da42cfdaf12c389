// A participant at another machine (tests/study/tls_netns_test.sh): joins `study serve` over
// HTTPS with the code the experimenter issued, answers the demographics, goes past the
// instructions and the practice, and plays the first round to its end (every robot stays but
// robot 0, which walks right). The server's certificate is trusted through NODE_EXTRA_CA_CERTS.
//   node tests/study/tls_participant.mjs https://ADDR:PORT/ CODE
const [base, code] = process.argv.slice(2);
const fail = (m) => { console.error(`tls_participant: ${m}`); process.exit(1); };
async function call(method, p, body) {
  const init = {method, headers: {}};
  if (body !== undefined) {
    init.headers['Content-Type'] = 'application/json';
    init.body = JSON.stringify(body);
  }
  const r = await fetch(new URL(p, base), init);
  return {status: r.status, json: await r.json()};
}
const ok = (r, what) => { if (r.status !== 200) fail(`${what}: ${r.status} ${JSON.stringify(r.json)}`); return r.json; };

const joined = ok(await call('POST', '/api/join', {code}), 'join');
console.log(`ok   joined over TLS as ${joined.id}`);
const api = (v) => `/api/p/${joined.id}/${joined.token}/${v}`;
ok(await call('POST', api('demographics'), {answers: {age: '25-34', gaming: 'weekly', robotics: 'some'}}), 'demographics');
for (let guard = 0; guard < 10; ++guard) {
  const s = ok(await call('GET', api('status')), 'status');
  if (s.stage === 'instructions' || s.stage === 'practice') {
    ok(await call('POST', api('continue'), {}), `continue from ${s.stage}`);
    continue;
  }
  if (s.stage !== 'round') fail(`unexpected stage ${s.stage}`);
  const play = s.play_url;
  ok(await call('POST', `${play}api/start`, {}), 'start');
  let state = ok(await call('GET', `${play}api/state`), 'state');
  while (state.status === 'playing') {
    for (let i = 0; i < state.robots.length; ++i) {
      if (state.with_comm) ok(await call('POST', `${play}api/message`, {robot: i, message: i}), 'message');
      ok(await call('POST', `${play}api/action`, {robot: i, action: i === 0 ? 1 : 4}), 'action');
    }
    state = ok(await call('GET', `${play}api/state`), 'state');
  }
  if (state.status !== 'round_over') fail(`the round ended as ${state.status}`);
  console.log(`ok   ${joined.id} finished round ${s.round_key} (${state.step} steps)`);
  process.exit(0);
}
fail('no round reached');
