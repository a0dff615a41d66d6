// The rig console's script: the queue, one campaign's live view (progress,
// each trial's figures as the daemon draws them, results per condition, the
// report), operator prompts, submit and cancel. It talks to the daemon's
// API with the token as an Authorization header (never a cookie), reads the
// event stream with fetch (EventSource cannot send a header), and puts every
// string that came from a campaign into the page as text, never as markup.
'use strict';

const rig = {
  token: sessionStorage.getItem('rig-token') || '',
  selected: null,
  stream: null,
  prompt: null,
  promptTimer: null,
  jobs: [],
  errors: [],
  answered: new Set(),
  plotGeneration: 0,
  promptCheck: null,
  reportAsked: new Set(),
};
window.rigErrors = rig.errors;
// Each trial's figures as they were shown, and when (the browser test logs
// how long after the read-back that was).
window.rigPlots = [];

function noteError(text) {
  rig.errors.push(String(text));
  const box = document.getElementById('errors');
  box.hidden = false;
  box.textContent = rig.errors.slice(-3).join(' · ');
}
window.addEventListener('error', (e) => noteError(e.message || 'script error'));
window.addEventListener('unhandledrejection', (e) => noteError(e.reason && e.reason.message ? e.reason.message : e.reason));
document.addEventListener('securitypolicyviolation', (e) => noteError('blocked by the page policy: ' + e.violatedDirective + ' ' + e.blockedURI));

function $(id) { return document.getElementById(id); }

function el(tag, text, cls) {
  const node = document.createElement(tag);
  if (text !== undefined && text !== null) node.textContent = String(text);
  if (cls) node.className = cls;
  return node;
}

class ApiError extends Error {
  constructor(status, message) { super(message); this.status = status; }
}

async function api(path, options = {}) {
  const headers = Object.assign({}, options.headers || {});
  if (rig.token) headers['Authorization'] = 'Bearer ' + rig.token;
  if (options.body !== undefined) headers['Content-Type'] = 'application/json';
  const response = await fetch(path, Object.assign({}, options, { headers }));
  if (response.status === 401) {
    $('token-box').hidden = false;
    throw new ApiError(401, 'this daemon needs its token');
  }
  return response;
}

async function json(path, options) {
  const response = await api(path, options);
  const body = await response.json().catch(() => ({}));
  if (!response.ok) throw new ApiError(response.status, body.error || response.statusText);
  return body;
}

function duration(seconds) {
  if (seconds === null || seconds === undefined || !isFinite(seconds)) return '–';
  const s = Math.max(0, Math.round(seconds));
  const h = Math.floor(s / 3600), m = Math.floor((s % 3600) / 60), r = s % 60;
  if (h > 0) return h + ' h ' + String(m).padStart(2, '0') + ' min';
  if (m > 0) return m + ' min ' + String(r).padStart(2, '0') + ' s';
  return r + ' s';
}

function number(x) {
  if (x === null || x === undefined || !isFinite(x)) return '–';
  const a = Math.abs(x);
  if (a !== 0 && (a >= 1e6 || a < 1e-3)) return x.toExponential(3);
  // Four significant figures; trailing zeros after the point dropped only.
  return String(Number(x.toPrecision(4)));
}

// ---- the queue and devices ------------------------------------------------

async function refreshQueue() {
  let body;
  try {
    body = await json('/campaigns');
    $('link').textContent = 'connected · ' + new Date().toLocaleTimeString();
  } catch (e) {
    $('link').textContent = e.status === 401 ? 'needs the token' : 'not connected: ' + e.message;
    return;
  }
  rig.jobs = body.campaigns || [];
  const tbody = $('queue').tBodies[0];
  tbody.replaceChildren();
  $('queue-empty').hidden = rig.jobs.length > 0;
  for (const job of rig.jobs.slice().reverse()) {
    const row = el('tr');
    row.dataset.id = job.id;
    if (job.id === rig.selected) row.classList.add('selected');
    row.append(el('td', job.id), el('td', job.campaign), el('td', job.state, 'state'));
    const p = job.progress;
    row.append(el('td', p && p.campaign_steps ? (p.campaign_step + 1) + ' / ' + p.campaign_steps : ''));
    row.append(el('td', job.submitted_utc));
    const cell = el('td');
    if (job.state === 'queued' || job.state === 'running') {
      const b = el('button', 'Cancel…', 'danger');
      b.dataset.cancel = job.id;
      b.addEventListener('click', (e) => { e.stopPropagation(); askCancel(job); });
      cell.append(b);
    }
    row.append(cell);
    row.addEventListener('click', () => select(job.id));
    tbody.append(row);
  }
  if (rig.selected) {
    const job = rig.jobs.find((j) => j.id === rig.selected);
    if (job) showJob(job);
  }
  // A prompt waiting in a campaign this page is not looking at: go to it,
  // so that every operator step is shown whatever the page was showing.
  if (!rig.prompt) {
    const asking = rig.jobs.find((j) => j.state === 'running' && j.prompt && !rig.answered.has(j.prompt.id));
    if (asking && asking.id !== rig.selected) select(asking.id);
  }
  try {
    const d = await json('/devices');
    const list = $('devices');
    list.replaceChildren();
    if (d.devices.length === 0) list.append(el('li', 'none in use yet', 'muted'));
    for (const dev of d.devices) {
      list.append(el('li', dev.device + ': ' + (dev.busy ? 'in use by ' + dev.job : 'free')));
    }
  } catch (e) { /* the queue line says what is wrong */ }
}

async function loadFiles() {
  let files;
  try { files = await json('/files'); } catch (e) { return; }
  const campaigns = $('campaign-file');
  campaigns.replaceChildren();
  for (const f of files.campaigns) {
    const o = el('option', f);
    o.value = f;
    campaigns.append(o);
  }
  const stations = $('station-file');
  stations.replaceChildren();
  const own = el('option', "the campaign's own (else " + files.default_station + ')');
  own.value = '';
  stations.append(own);
  for (const f of files.stations) {
    const o = el('option', f);
    o.value = f;
    stations.append(o);
  }
}

async function submit(event) {
  event.preventDefault();
  const request = { campaign: $('campaign-file').value };
  if ($('station-file').value) request.station = $('station-file').value;
  $('submit-result').textContent = 'submitting…';
  try {
    const job = await json('/campaigns', { method: 'POST', body: JSON.stringify(request) });
    $('submit-result').textContent = 'queued as ' + job.id + ' (' + job.state + ')';
    await refreshQueue();
    select(job.id);
  } catch (e) {
    $('submit-result').textContent = 'refused: ' + e.message;
  }
}

function askCancel(job) {
  const dialog = $('confirm');
  $('confirm-text').textContent = 'Cancel campaign ' + job.id + ' (' + job.campaign + ')? ' +
    (job.state === 'running' ? 'The robot is stopped and the brake released first; the data so far is kept.' : 'It has not started.');
  dialog.returnValue = '';
  dialog.onclose = async () => {
    if (dialog.returnValue !== 'yes') return;
    try {
      await json('/campaigns/' + encodeURIComponent(job.id) + '/cancel', { method: 'POST' });
    } catch (e) { noteError('cancel ' + job.id + ': ' + e.message); }
    refreshQueue();
  };
  dialog.showModal();
}

// ---- one campaign -----------------------------------------------------------

async function select(id) {
  if (rig.selected === id) return;
  rig.selected = id;
  if (rig.stream) rig.stream.abort();
  closePrompt();
  $('figures').replaceChildren();
  $('plot-title').textContent = '';
  $('results').tBodies[0].replaceChildren();
  $('report-box').hidden = true;
  rig.reportAsked.delete(id);
  $('notice').textContent = '';
  $('job-box').hidden = false;
  for (const row of $('queue').tBodies[0].rows) row.classList.toggle('selected', row.dataset.id === id);
  try {
    const live = await json('/campaigns/' + encodeURIComponent(id) + '/live');
    if (live.plot) showPlot(live.plot);
    showResults(live.rows || []);
    if (live.prompt) openPrompt(id, live.prompt);
  } catch (e) { noteError(e.message); }
  follow(id);
}

function showJob(job) {
  $('job-id').textContent = job.id;
  $('job-name').textContent = job.campaign;
  $('job-state').textContent = job.state;
  $('job-message').textContent = job.message || '';
  $('progress-box').hidden = job.state !== 'running';
  if (job.progress) showProgress(job.progress);
  // A prompt posted before this page followed the stream is in the job.
  if (job.id === rig.selected && job.state === 'running' && job.prompt &&
      !rig.answered.has(job.prompt.id) && !(rig.prompt && rig.prompt.id === job.prompt.id)) {
    openPrompt(job.id, job.prompt);
  }
  // The dialog shows a prompt the job no longer has (a close this page
  // missed): look again shortly, as the job seen here may predate it.
  if (rig.prompt && rig.prompt.job === job.id && !(job.prompt && job.prompt.id === rig.prompt.id)) {
    checkPromptSoon(job.id);
  }
  if (['finished', 'failed', 'cancelled'].includes(job.state) && $('report-box').hidden && !rig.reportAsked.has(job.id)) {
    rig.reportAsked.add(job.id);
    loadReport(job.id);
  }
}

function showProgress(p) {
  if (p.campaign_steps) {
    $('progress').max = p.campaign_steps;
    $('progress').value = p.campaign_step;
    $('step-n').textContent = p.campaign_step + 1;
    $('step-of').textContent = p.campaign_steps;
  }
  $('step-protocol').textContent = p.protocol;
  $('step-what').textContent = p.what;
  $('elapsed').textContent = duration(p.elapsed_s);
  $('left').textContent = p.left_s === null || p.left_s === undefined ? 'estimated after the first step' : 'about ' + duration(p.left_s);
}

function showPlot(plot) {
  const box = $('figures');
  const figures = [];
  for (const f of plot.figures) {
    const img = el('img');
    img.alt = f.name;
    img.title = f.name;
    img.src = 'data:image/svg+xml;charset=utf-8,' + encodeURIComponent(f.svg);
    figures.push(img);
  }
  box.replaceChildren(...figures);
  $('plot-title').textContent = '· ' + plot.protocol + ', trial ' + (plot.trial + 1) + ' (' + plot.samples + ' samples)';
  box.dataset.protocol = plot.protocol;
  box.dataset.trial = plot.trial;
  box.dataset.readBackMs = plot.read_back_ms;
  // Shown means decoded and ready to paint, not only put in the page.
  // A plot replaced by the next trial's before it decoded is no error.
  const generation = ++rig.plotGeneration;
  const failed = () => { if (generation === rig.plotGeneration) noteError('a figure of ' + plot.protocol + ' trial ' + (plot.trial + 1) + ' could not be drawn'); };
  Promise.all(figures.map((img) => img.decode().catch(failed))).then(() => {
    const shown = Date.now();
    box.dataset.shownMs = shown;
    box.dataset.count = Number(box.dataset.count || 0) + 1;
    window.rigPlots.push({ protocol: plot.protocol, trial: plot.trial, figures: figures.length, readBackMs: plot.read_back_ms, shownMs: shown });
  });
}

function showResults(rows) {
  const tbody = $('results').tBodies[0];
  tbody.replaceChildren();
  for (const r of rows) {
    const row = el('tr');
    const interval = r.low === null || r.low === undefined ? 'needs two results' : number(r.low) + ' to ' + number(r.high);
    row.append(el('td', r.protocol), el('td', r.condition), el('td', r.n), el('td', number(r.mean)), el('td', interval), el('td', r.unit));
    tbody.append(row);
  }
}

async function loadReport(id) {
  try {
    const response = await api('/campaigns/' + encodeURIComponent(id) + '/report?format=html');
    if (!response.ok || rig.selected !== id) return;
    const html = await response.text();
    // A sandboxed frame with no scripts: the report is shown, never run.
    $('report').srcdoc = html;
    $('report-box').hidden = false;
    $('report-box').dataset.id = id;
  } catch (e) { noteError('report: ' + e.message); }
}

// The event stream, read with fetch so the token goes as a header.
async function follow(id, backoff = 500) {
  const control = new AbortController();
  rig.stream = control;
  let ended = false;
  let response;
  try {
    response = await api('/campaigns/' + encodeURIComponent(id) + '/events', { signal: control.signal });
  } catch (e) {
    // Not reachable just now (a restart, the network): try again.
    if (e.name !== 'AbortError' && e.status !== 401 && rig.selected === id && rig.stream === control) {
      $('link').textContent = 'reconnecting…';
      setTimeout(() => { if (rig.selected === id && rig.stream === control) follow(id, Math.min(backoff * 2, 10000)); }, backoff);
    }
    return;
  }
  if (!response.ok || !response.body) {
    if (response.status >= 500 && rig.selected === id) setTimeout(() => { if (rig.selected === id && rig.stream === control) follow(id, Math.min(backoff * 2, 10000)); }, backoff);
    return;
  }
  const reader = response.body.pipeThrough(new TextDecoderStream()).getReader();
  let buffer = '';
  try {
    for (;;) {
      const { value, done } = await reader.read();
      if (done) break;
      buffer += value;
      let end;
      while ((end = buffer.indexOf('\n\n')) >= 0) {
        const block = buffer.slice(0, end);
        buffer = buffer.slice(end + 2);
        const data = block.split('\n').filter((l) => l.startsWith('data:')).map((l) => l.slice(5).replace(/^ /, '')).join('\n');
        if (data) {
          const event = JSON.parse(data);
          if (event.event === 'end' || (event.event === 'state' && ['finished', 'failed', 'cancelled'].includes(event.job.state))) ended = true;
          handle(id, event);
        }
      }
    }
  } catch (e) {
    if (e.name === 'AbortError') return;
  }
  // The stream broke (the network, a daemon restart) while the campaign
  // runs: follow it again, waiting longer each time, up to 10 s.
  if (!ended && rig.selected === id && rig.stream === control) {
    $('link').textContent = 'reconnecting…';
    setTimeout(() => { if (rig.selected === id && rig.stream === control) follow(id, Math.min(backoff * 2, 10000)); }, backoff);
  }
}

function handle(id, event) {
  if (rig.selected !== id) return;
  switch (event.event) {
    case 'state': showJob(event.job); refreshQueue(); break;
    case 'step': showProgress(event.progress); break;
    case 'plot': showPlot(event); break;
    case 'results': showResults(event.rows); break;
    case 'prompt': openPrompt(id, event.prompt); break;
    case 'prompt_closed': if (rig.prompt && rig.prompt.id === event.id) closePrompt(event); break;
    case 'end': refreshQueue(); break;
    default: break;
  }
}

// ---- operator prompts -------------------------------------------------------

function openPrompt(id, prompt) {
  if (rig.answered.has(prompt.id)) return;
  rig.prompt = Object.assign({ job: id }, prompt);
  $('prompt-text').textContent = prompt.text;
  $('prompt-hint').textContent = prompt.hint || '';
  $('prompt-error').textContent = '';
  const choices = $('prompt-choices');
  choices.replaceChildren();
  for (const c of prompt.choices) {
    const b = el('button', c === 'done' ? 'Done' : c);
    b.type = 'button';
    b.dataset.choice = c;
    b.addEventListener('click', () => answer(c));
    choices.append(b);
  }
  const deadline = prompt.deadline_unix_ms || Date.now() + prompt.timeout_s * 1000;
  const tick = () => {
    $('prompt-timeout').textContent = 'Answer within ' + duration((deadline - Date.now()) / 1000) + ': ' + prompt.on_timeout + '.';
  };
  tick();
  clearInterval(rig.promptTimer);
  rig.promptTimer = setInterval(tick, 1000);
  const dialog = $('prompt');
  dialog.dataset.id = prompt.id;
  if (!dialog.open) dialog.showModal();
}

// Ask the daemon which prompt, if any, the job waits on now, and show that.
function checkPromptSoon(id) {
  clearTimeout(rig.promptCheck);
  rig.promptCheck = setTimeout(async () => {
    try {
      const live = await json('/campaigns/' + encodeURIComponent(id) + '/live');
      if (!rig.prompt || rig.prompt.job !== id) return;
      if (!live.prompt) closePrompt();
      else if (live.prompt.id !== rig.prompt.id) openPrompt(id, live.prompt);
    } catch (e) { /* the queue line says what is wrong */ }
  }, 1500);
}

function closePrompt(event) {
  clearInterval(rig.promptTimer);
  rig.prompt = null;
  const dialog = $('prompt');
  if (dialog.open) dialog.close();
  if (event && event.how !== 'answered') $('notice').textContent = 'The operator step was ' + event.how + '.';
}

async function answer(choice) {
  const p = rig.prompt;
  if (!p) return;
  rig.answered.add(p.id);
  for (const b of $('prompt-choices').querySelectorAll('button')) b.disabled = true;
  try {
    await json('/campaigns/' + encodeURIComponent(p.job) + '/prompt', {
      method: 'POST',
      body: JSON.stringify({ prompt: p.id, answer: choice }),
    });
    // The next prompt may already be showing (the run goes on as soon as
    // the answer is in): close only the one answered.
    if (rig.prompt && rig.prompt.id === p.id) closePrompt();
  } catch (e) {
    if (e.status === 409) {
      // Answered elsewhere, timed out or withdrawn: this one is over.
      closePrompt();
      checkPromptSoon(p.job);
      $('notice').textContent = e.message;
      return;
    }
    rig.answered.delete(p.id);
    $('prompt-error').textContent = e.message;
    for (const b of $('prompt-choices').querySelectorAll('button')) b.disabled = false;
  }
}

// A prompt dialog closes only by an answer: Escape does not dismiss it.
function keepPromptOpen(event) { event.preventDefault(); }

// ---- start ------------------------------------------------------------------

function start() {
  const hash = new URLSearchParams(location.hash.slice(1));
  if (hash.get('token')) {
    rig.token = hash.get('token');
    sessionStorage.setItem('rig-token', rig.token);
    history.replaceState(null, '', location.pathname);
  }
  $('token-form').addEventListener('submit', (e) => {
    e.preventDefault();
    rig.token = $('token').value;
    sessionStorage.setItem('rig-token', rig.token);
    $('token-box').hidden = true;
    loadFiles();
    refreshQueue();
  });
  $('submit-form').addEventListener('submit', submit);
  $('prompt').addEventListener('cancel', keepPromptOpen);
  $('prompt-cancel').addEventListener('click', () => {
    const job = rig.jobs.find((j) => rig.prompt && j.id === rig.prompt.job);
    if (job) askCancel(job);
  });
  loadFiles();
  refreshQueue();
  setInterval(refreshQueue, 2000);
}

start();
