// The `mixture study serve` page (docs/user-study.md, "HTTP API of study serve"). Plain
// JavaScript, no libraries. The participant joins (POST /api/join) and the page then follows
// GET /api/p/<id>/<token>/status (polled; it is also the tab's heartbeat): demographics,
// per condition its instructions, practice rounds and rounds (the record page of the round in
// <iframe id="play-frame">), the raw NASA-TLX and SUS forms, and a closing screen.
// {id, token} live in sessionStorage, so a reload of the tab resumes where it was.
//
// For tests, window.mixtureStudy = {status} is the last status answer the page rendered.
'use strict';

(function () {
  const POLL_MS = 700;            // status poll (and heartbeat)
  const RETRY_MS = 2000;          // join while the id is active in another tab (409)
  const NET_RETRY_MS = 1500;      // after a failed request
  const STORE_KEY = 'mixture-study';
  const ID_RE = /^[A-Za-z0-9_-]{1,32}$/;
  const CODE_RE = /^[A-Za-z0-9 -]{8,16}$/;
  // How participants join (GET /api/study): 'code' (the experimenter's codes) or 'id' (a pilot).
  let joinMode = 'code';

  // Raw NASA-TLX (Hart & Staveland 1988): the six subscales' standard questions and anchors.
  const TLX = {
    mental: {title: 'Mental Demand', q: 'How mentally demanding was the task?', lo: 'Very low', hi: 'Very high'},
    physical: {title: 'Physical Demand', q: 'How physically demanding was the task?', lo: 'Very low', hi: 'Very high'},
    temporal: {title: 'Temporal Demand', q: 'How hurried or rushed was the pace of the task?', lo: 'Very low', hi: 'Very high'},
    performance: {title: 'Performance', q: 'How successful were you in accomplishing what you were asked to do?', lo: 'Perfect', hi: 'Failure'},
    effort: {title: 'Effort', q: 'How hard did you have to work to accomplish your level of performance?', lo: 'Very low', hi: 'Very high'},
    frustration: {title: 'Frustration', q: 'How insecure, discouraged, irritated, stressed, and annoyed were you?', lo: 'Very low', hi: 'Very high'},
  };
  const TLX_ORDER = ['mental', 'physical', 'temporal', 'performance', 'effort', 'frustration'];

  // System Usability Scale (Brooke 1996), the ten items in the standard order.
  const SUS_ITEMS = [
    'I think that I would like to use this system frequently.',
    'I found the system unnecessarily complex.',
    'I thought the system was easy to use.',
    'I think that I would need the support of a technical person to be able to use this system.',
    'I found the various functions in this system were well integrated.',
    'I thought there was too much inconsistency in this system.',
    'I would imagine that most people would learn to use this system very quickly.',
    'I found the system very cumbersome to use.',
    'I felt very confident using the system.',
    'I needed to learn a lot of things before I could get going with this system.',
  ];
  const SUS_SCALE = ['Strongly disagree', 'Disagree', 'Neutral', 'Agree', 'Strongly agree'];

  const STAGE_TITLES = {
    demographics: 'About you',
    instructions: 'Instructions',
    practice: 'Practice',
    round: 'Study round',
    tlx: 'Questionnaire: workload (NASA-TLX)',
    sus: 'Questionnaire: usability (SUS)',
    done: 'Thank you',
  };

  const $ = (id) => document.getElementById(id);

  let session = loadSession();      // {id, token, accepted}: accepted = practice round_key let in
  let status = null;                // the last status answer
  let screenKey = '';               // what the built screen shows; rebuilt when it changes
  let pollTimer = null;
  let joinTimer = null;
  let busy = false;                 // a form or button request is in flight

  // ------------------------------------------------------------------ helpers

  function loadSession() {
    try {
      const s = JSON.parse(sessionStorage.getItem(STORE_KEY) || 'null');
      if (s && typeof s.id === 'string' && typeof s.token === 'string') return s;
    } catch (_) { /* none */ }
    return null;
  }
  function saveSession() {
    if (session) sessionStorage.setItem(STORE_KEY, JSON.stringify(session));
    else sessionStorage.removeItem(STORE_KEY);
  }

  function showError(text) { $('error').textContent = text || ''; }

  function el(tag, attrs, ...children) {
    const e = document.createElement(tag);
    for (const [k, v] of Object.entries(attrs || {})) {
      if (v === undefined || v === null || v === false) continue;
      if (k === 'text') e.textContent = v;
      else if (k === 'className') e.className = v;
      else if (k.startsWith('on')) e.addEventListener(k.slice(2), v);
      else e.setAttribute(k, v === true ? '' : String(v));
    }
    for (const c of children) {
      if (c === null || c === undefined || c === false) continue;
      e.appendChild(typeof c === 'string' ? document.createTextNode(c) : c);
    }
    return e;
  }

  function fmt(v) {
    if (typeof v !== 'number') return '–';
    return Number.isInteger(v) ? String(v) : v.toFixed(2);
  }

  // Sends a request; answers {ok, status, body}. status 0 = the server could not be reached.
  async function request(method, url, body) {
    let res;
    try {
      res = await fetch(url, {
        method,
        cache: 'no-store',
        headers: body !== undefined ? {'Content-Type': 'application/json'} : undefined,
        body: body !== undefined ? JSON.stringify(body) : undefined,
      });
    } catch (err) {
      return {ok: false, status: 0, body: {error: `cannot reach the server (${err.message})`}};
    }
    let data = null;
    try { data = await res.json(); } catch (_) { data = null; }
    if (!res.ok && !(data && typeof data.error === 'string')) data = {error: `HTTP ${res.status} ${res.statusText}`};
    return {ok: res.ok, status: res.status, body: data};
  }

  function api(verb) { return `/api/p/${encodeURIComponent(session.id)}/${session.token}/${verb}`; }

  // ------------------------------------------------------------------ joining

  function showJoin(prefill) {
    stopPolling();
    status = null;
    screenKey = '';
    $('screen').hidden = true;
    $('screen').textContent = '';
    $('join-screen').hidden = false;
    $('stage').textContent = 'welcome';
    $('progress').textContent = '';
    $('who').textContent = '';
    if (prefill !== undefined) $('join-id').value = prefill;
    setJoinButtons(true);
  }

  function setJoinButtons(enabled) {
    $('join-btn').disabled = !enabled;
    $('assign-btn').disabled = !enabled;
    $('join-id').disabled = !enabled;
  }

  function cancelJoinRetry() {
    if (joinTimer !== null) clearTimeout(joinTimer);
    joinTimer = null;
  }

  // id: the participant's code (or, in a pilot, an id; '' for "assign me one").
  async function join(id) {
    cancelJoinRetry();
    if (joinMode === 'code' && !CODE_RE.test(id)) {
      showError('A code has 8 letters and digits, as on your slip (e.g. abcd-efgh).');
      return;
    }
    if (joinMode === 'id' && id !== '' && !ID_RE.test(id)) {
      showError('A participant id is 1 to 32 letters, digits, "_" or "-".');
      return;
    }
    setJoinButtons(false);
    const body = joinMode === 'code' ? {code: id} : (id === '' ? {} : {id});
    const r = await request('POST', '/api/join', body);
    if (r.ok && r.body && typeof r.body.token === 'string') {
      session = {id: r.body.id, token: r.body.token, accepted: '', code: joinMode === 'code' ? id : ''};
      saveSession();
      showError('');
      $('join-screen').hidden = true;
      schedulePoll(0);
      return;
    }
    if (r.status === 409 || r.status === 0) {
      // the id is still active in another (maybe closed) tab: try again every 2 s
      // (the buttons stay usable: another id or a new click cancels the retries)
      showError(`${r.body.error} – trying again every ${RETRY_MS / 1000} s…`);
      setJoinButtons(true);
      joinTimer = setTimeout(() => join(id), RETRY_MS);
      return;
    }
    showError(r.body.error);
    setJoinButtons(true);
  }

  $('join-btn').addEventListener('click', () => {
    const id = $('join-id').value.trim();
    if (id === '') {
      showError(joinMode === 'code' ? 'Please enter the code on your slip.'
        : 'Please enter your participant id, or press "Assign me an id".');
      return;
    }
    join(id);
  });
  $('join-id').addEventListener('keydown', (e) => {
    if (e.key === 'Enter') { e.preventDefault(); $('join-btn').click(); }
  });
  $('assign-btn').addEventListener('click', () => join(''));

  // ------------------------------------------------------------------ status

  // One status request at a time, so that answers cannot arrive out of order (an older stage
  // drawn over a newer one); a poll asked for while one is in flight runs right after it.
  let polling = false;
  let pollAgain = false;

  function stopPolling() {
    if (pollTimer !== null) clearTimeout(pollTimer);
    pollTimer = null;
  }
  function schedulePoll(ms) {
    if (polling) {
      if (ms === 0) pollAgain = true;
      return;
    }
    stopPolling();
    pollTimer = setTimeout(poll, ms);
  }

  async function poll() {
    pollTimer = null;
    if (!session) return;
    if (polling) { pollAgain = true; return; }
    polling = true;
    const mine = session.token;
    const r = await request('GET', api('status'));
    polling = false;
    const again = pollAgain;
    pollAgain = false;
    if (!session || session.token !== mine) return;   // re-joined (or left) meanwhile
    let next = null;                                   // ms to the next poll; null = none
    if (r.ok) {
      if (/^cannot reach|^status \(/.test($('error').textContent)) showError('');
      status = r.body;
      render();
      next = status.stage === 'done' ? null : POLL_MS;
    } else if (r.status === 0) {
      showError(`${r.body.error}; retrying`);
      next = NET_RETRY_MS;
    } else if (r.status === 404) {
      // the server does not know this id any more (restarted): join again with it
      join(session.code || session.id);
    } else if (r.status === 403) {
      // another tab took this participant over
      const id = session.code || session.id;
      session = null;
      saveSession();
      showJoin(id);
      showError(r.body.error);
    } else {
      showError(`status (${r.status}): ${r.body.error}`);
      next = NET_RETRY_MS;
    }
    if (next !== null) schedulePoll(again ? 0 : next);
  }

  async function send(verb, body) {
    if (busy) return false;
    busy = true;
    const btns = document.querySelectorAll('#screen button');
    for (const b of btns) b.disabled = true;
    const r = await request('POST', api(verb), body);
    busy = false;
    for (const b of btns) b.disabled = false;
    if (!r.ok) {
      showError(`${verb} (${r.status}): ${r.body.error}`);
      if (r.status === 403) schedulePoll(0);     // poll() shows the join screen
      return false;
    }
    showError('');
    schedulePoll(0);
    return true;
  }

  // ------------------------------------------------------------------ screens

  function progressText(s) {
    const n = s.cells_total || 0;
    if (s.stage === 'done') return `all ${n} parts done`;
    if (s.stage === 'demographics') return `before part 1 of ${n}`;
    let k = Math.min(n, (s.cells_done || 0) + 1);
    if (s.stage === 'tlx' || s.stage === 'sus') {
      // the questionnaires belong to the part just played: the last one done
      k = Math.max(1, Math.min(n, s.cells_done || 0));
    } else if (session.part !== k) {
      session.part = k;
      saveSession();
    }
    return `part ${k} of ${n}`;
  }

  function resultText(lr) {
    if (!lr) return '';
    const what = lr.practice ? `practice round ${lr.round + 1}` : `round ${lr.round + 1} (${lr.condition}, ${lr.level})`;
    return `Last ${what}: ${lr.won ? 'won – every fire put out' : 'not won'} in ${lr.steps} steps, ` +
      `score ${fmt(lr.score)}, fires found ${fmt(lr.fires_found)}, put out ${fmt(lr.fires_extinguished)}.`;
  }

  function keyOf(s) {
    if (s.stage === 'practice') {
      const between = s.practice_played > 0 && session.accepted !== s.round_key;
      return `practice:${s.round_key}:${between ? 'between' : 'play'}:${s.play_url}`;
    }
    if (s.stage === 'round') return `round:${s.round_key}:${s.play_url}`;
    return `${s.stage}:${s.condition}:${s.cells_done}`;
  }

  function render() {
    const s = status;
    window.mixtureStudy = {status: s, screen: s.stage};
    $('stage').textContent = s.stage;
    $('progress').textContent = progressText(s);
    $('who').textContent = `participant ${s.id}`;
    if (s.study) {
      $('study-title').textContent = s.study;
      document.title = s.study;
    }
    const key = keyOf(s);
    if (key === screenKey) return;
    screenKey = key;
    const screen = $('screen');
    screen.textContent = '';
    screen.hidden = false;
    screen.className = `study-screen stage-${s.stage}`;
    const build = {
      demographics: buildDemographics, instructions: buildInstructions, practice: buildPlay,
      round: buildPlay, tlx: buildTlx, sus: buildSus, done: buildDone,
    }[s.stage];
    if (build) build(screen, s);
    else screen.appendChild(el('p', {text: `Unknown stage "${s.stage}".`}));
  }

  function heading(s, text) {
    return el('h2', {text: text || STAGE_TITLES[s.stage] || s.stage});
  }

  function welcomeBlock(s) {
    return s.welcome ? el('p', {className: 'study-welcome', text: s.welcome}) : null;
  }

  function buildDemographics(screen, s) {
    session.welcomed = true;
    saveSession();
    const form = el('form', {id: 'demo-form', className: 'panel', novalidate: true});
    form.appendChild(heading(s, 'Welcome'));
    form.appendChild(welcomeBlock(s));
    form.appendChild(el('p', {text: 'First, a few questions about you.'}));
    for (const f of s.demographics || []) {
      const id = `demo-${f.name}`;
      const field = el('div', {className: 'study-field'}, el('label', {for: id, text: f.label}));
      if (Array.isArray(f.choices) && f.choices.length > 0) {
        const sel = el('select', {id, name: f.name});
        sel.appendChild(el('option', {value: '', text: '– please choose –', selected: true, disabled: true}));
        for (const c of f.choices) sel.appendChild(el('option', {value: c, text: c}));
        field.appendChild(sel);
      } else {
        field.appendChild(el('input', {id, name: f.name, type: 'text', maxlength: 200, autocomplete: 'off'}));
      }
      form.appendChild(field);
    }
    form.appendChild(el('button', {id: 'submit-btn', type: 'submit', className: 'primary', text: 'Submit'}));
    form.addEventListener('submit', (e) => {
      e.preventDefault();
      const answers = {};
      for (const f of s.demographics || []) {
        const input = form.elements.namedItem(f.name);
        const v = input ? input.value : '';
        if (input && input.tagName === 'SELECT' && v === '') {
          showError(`Please answer "${f.label}".`);
          input.focus();
          return;
        }
        answers[f.name] = v;
      }
      send('demographics', {answers});
    });
    screen.appendChild(form);
  }

  function buildInstructions(screen, s) {
    const box = el('div', {className: 'panel'});
    const first = !s.last_round && (s.cells_done || 0) === 0;
    if (first && s.welcome && !session.welcomed) box.appendChild(welcomeBlock(s));
    box.appendChild(heading(s, `Instructions – ${s.condition === 'withComm' ? 'with messages' : 'actions only'}`));
    box.appendChild(el('p', {className: 'study-instructions', text: s.instructions || ''}));
    if (s.with_comm) {
      box.appendChild(el('p', {className: 'muted',
        text: 'In this part every robot also needs a message each step: click a letter in the palette.'}));
    }
    if (s.tick_seconds > 0) {
      box.appendChild(el('p', {className: 'muted', text: `The world moves on every ${s.tick_seconds} s.`}));
    }
    const what = s.practice_rounds > 0
      ? `You will first have up to ${s.practice_rounds} practice round${s.practice_rounds > 1 ? 's' : ''}, then the study rounds.`
      : 'The study rounds follow.';
    box.appendChild(el('p', {text: what}));
    box.appendChild(el('button', {id: 'continue-btn', type: 'button', className: 'primary', text: 'Continue',
      onclick: () => send('continue', {})}));
    screen.appendChild(box);
  }

  function buildPlay(screen, s) {
    const practice = s.stage === 'practice';
    const bar = el('div', {className: 'panel study-playbar'});
    const title = practice
      ? `Practice round ${s.practice_played + 1} of ${s.practice_rounds}`
      : `Study round ${s.round + 1} of ${s.rounds_per_cell} – level ${s.level}`;
    bar.appendChild(el('h2', {text: `${title} (${s.condition === 'withComm' ? 'with messages' : 'actions only'})`}));
    if (s.last_round) bar.appendChild(el('p', {id: 'last-result', className: 'study-result', text: resultText(s.last_round)}));
    const between = practice && s.practice_played > 0 && session.accepted !== s.round_key;
    if (practice) {
      const buttons = el('div', {className: 'study-buttons'});
      if (between) {
        buttons.appendChild(el('button', {id: 'practice-again-btn', type: 'button', className: 'primary',
          text: 'Practice again', onclick: () => {
            session.accepted = s.round_key;
            saveSession();
            render();
          }}));
      }
      buttons.appendChild(el('button', {id: 'go-on-btn', type: 'button', className: between ? '' : 'secondary',
        text: 'Go on to the study rounds', onclick: () => send('continue', {})}));
      bar.appendChild(buttons);
    } else {
      bar.appendChild(el('p', {className: 'muted', text: 'Press Enter (or Start) in the game to begin a round; when it ends the next part opens here.'}));
    }
    screen.appendChild(bar);
    if (between) return;
    if (practice) {
      session.accepted = s.round_key;
      saveSession();
    }
    const frame = el('iframe', {id: 'play-frame', title: 'the game', src: s.play_url});
    frame.addEventListener('load', () => {
      try { frame.contentWindow.focus(); } catch (_) { /* best effort */ }
    });
    screen.appendChild(frame);
  }

  function buildTlx(screen, s) {
    const form = el('form', {id: 'tlx-form', className: 'panel', novalidate: true});
    form.appendChild(heading(s));
    if (s.last_round) form.appendChild(el('p', {id: 'last-result', className: 'study-result', text: resultText(s.last_round)}));
    form.appendChild(el('p', {text: `Think of the part you just finished (${s.condition === 'withComm' ? 'with messages' : 'actions only'}). ` +
      'Move each slider to where it describes your experience.'}));
    const names = Array.isArray(s.tlx_subscales) && s.tlx_subscales.length ? s.tlx_subscales : TLX_ORDER;
    for (const name of names) {
      const d = TLX[name] || {title: name, q: name, lo: 'Very low', hi: 'Very high'};
      const id = `tlx-${name}`;
      const out = el('output', {for: id, className: 'tlx-value', text: '50'});
      const input = el('input', {id, name, type: 'range', min: 0, max: 100, step: 5, value: 50,
        oninput: () => { out.textContent = input.value; }});
      form.appendChild(el('div', {className: 'study-field tlx-item'},
        el('label', {for: id}, el('strong', {text: d.title}), ' – ', d.q),
        el('div', {className: 'tlx-scale'}, el('span', {className: 'muted', text: d.lo}), input,
          el('span', {className: 'muted', text: d.hi}), out)));
    }
    form.appendChild(el('button', {id: 'submit-btn', type: 'submit', className: 'primary', text: 'Submit'}));
    form.addEventListener('submit', (e) => {
      e.preventDefault();
      const body = {};
      for (const name of names) body[name] = Number(form.elements.namedItem(name).value);
      send('tlx', body);
    });
    screen.appendChild(form);
  }

  function buildSus(screen, s) {
    const form = el('form', {id: 'sus-form', className: 'panel', novalidate: true});
    form.appendChild(heading(s));
    form.appendChild(el('p', {text: 'For each statement, how much do you agree? ("the system" = the game ' +
      `as you used it in the part just finished, ${s.condition === 'withComm' ? 'with messages' : 'actions only'}.)`}));
    const table = el('table', {className: 'sus-table'});
    const head = el('tr', {}, el('th', {text: ''}));
    for (const t of SUS_SCALE) head.appendChild(el('th', {text: t}));
    table.appendChild(el('thead', {}, head));
    const body = el('tbody');
    SUS_ITEMS.forEach((text, i) => {
      const tr = el('tr', {}, el('td', {className: 'sus-item', text: `${i + 1}. ${text}`}));
      for (let v = 1; v <= 5; v++) {
        const id = `sus${i + 1}-${v}`;
        tr.appendChild(el('td', {className: 'sus-choice'},
          el('input', {type: 'radio', id, name: `sus${i + 1}`, value: v, 'aria-label': `${SUS_SCALE[v - 1]} (${v})`})));
      }
      body.appendChild(tr);
    });
    table.appendChild(body);
    form.appendChild(table);
    form.appendChild(el('button', {id: 'submit-btn', type: 'submit', className: 'primary', text: 'Submit'}));
    form.addEventListener('submit', (e) => {
      e.preventDefault();
      const answers = [];
      for (let i = 1; i <= 10; i++) {
        const c = form.querySelector(`input[name="sus${i}"]:checked`);
        if (!c) {
          showError(`Please answer statement ${i}.`);
          return;
        }
        answers.push(Number(c.value));
      }
      send('sus', {answers});
    });
    screen.appendChild(form);
  }

  function buildDone(screen, s) {
    const box = el('div', {id: 'done', className: 'panel'});
    box.appendChild(heading(s));
    box.appendChild(el('p', {text: 'You have finished the study. Everything you did is saved. ' +
      'Thank you very much for taking part – you can close this page now.'}));
    if (s.last_round) box.appendChild(el('p', {className: 'muted', text: resultText(s.last_round)}));
    screen.appendChild(box);
  }

  // ------------------------------------------------------------------ start

  // The study's name, welcome and join mode, shown on the first screen.
  async function loadStudy() {
    const r = await request('GET', '/api/study');
    if (!r.ok || !r.body) return;
    joinMode = r.body.join === 'id' ? 'id' : 'code';
    if (typeof r.body.study === 'string' && r.body.study) $('join-title').textContent = r.body.study;
    if (typeof r.body.welcome === 'string' && r.body.welcome) $('join-text').textContent = r.body.welcome;
    $('join-label').textContent = joinMode === 'code' ? 'Participant code' : 'Participant id';
    $('join-id').placeholder = joinMode === 'code' ? 'e.g. abcd-efgh' : 'e.g. p07';
    $('join-hint').textContent = joinMode === 'code' ? 'Enter the code on the slip the experimenter gave you.'
      : 'Enter the participant id the experimenter gave you, or ask for a new one.';
    $('assign-btn').hidden = joinMode === 'code';
  }

  loadStudy().then(() => {
    if (session) {
      $('join-screen').hidden = true;
      schedulePoll(0);
    } else {
      showJoin();
    }
  });
})();
