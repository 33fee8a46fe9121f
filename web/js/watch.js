// Watching together: a job on the server gets a link (`?watch=<job id>`) that any browser opens
// to follow the same job live over its websocket, or to replay it once it has finished. The page
// that opens it must come from the same server (the link is this page's own address).
//
// The link is the job's id and nothing else: GET /api/jobs/{id} gives the spec the job was
// submitted with (docs/api.md), and the watching page's controls show it. A link that carries a
// spec in its hash (`#spec=…`, as the page's own "Link" does; watch links did until 2026-12-21,
// when the job's answer had no spec) is still read where the server gives none; without either,
// the page still watches, and its controls follow what the stream tells: the scenario (from the
// curve columns) and the particle size (from the lattice).

import { authHeaders } from './server.js';

const $ = (id) => document.getElementById(id);

/** The job id of a watch link opened in this page, or null. */
export function watchedJobId() {
  const id = new URLSearchParams(location.search).get('watch');
  return id && id.trim() ? id.trim() : null;
}

/** The spec the link carries (`#spec=`), or null. */
export function linkSpec() {
  const s = new URLSearchParams(location.hash.slice(1)).get('spec');
  if (!s) return null;
  try { return JSON.parse(s); } catch (_) { return null; }
}

/** The link that watches `run`'s job: this page's address with `?watch=` and nothing else (other
 *  query fields, such as `canvas2d`, are this browser's own and stay out; the spec comes from the
 *  server). */
export function watchLink(run) {
  const url = new URL(location.pathname, location.origin);
  url.searchParams.set('watch', run.jobId);
  return url.href;
}

/**
 * The job of a watch link, from GET /api/jobs/{id}: the job, or null after a message on the page
 * that says why not (no server here, no such job, a token needed, a calibration).
 */
export async function fetchWatchedJob(id) {
  let res;
  try {
    res = await fetch(`/api/jobs/${encodeURIComponent(id)}`, { cache: 'no-store', headers: authHeaders() });
  } catch (_) {
    note(`No job server answers here, so job ${id} cannot be watched: open the link on the page of the server that runs it.`);
    return null;
  }
  if (!res.ok) {
    note(res.status === 404
      ? `No such job: ${id} is not on this server (a mistyped or cut link, or the server's data was cleared). The lab runs as usual.`
      : res.status === 401
        ? `This server needs its token to show job ${id}: enter it in the token field and open the link again.`
        : `The server could not show job ${id} (${res.status}). The lab runs as usual.`);
    return null;
  }
  let job;
  try { job = await res.json(); } catch (_) { job = null; }
  if (!job || !job.id) {
    note(`The answer for job ${id} is not a job: is this the page of a DLSM server?`);
    return null;
  }
  if (job.kind === 'calibration') {
    note(`Job ${id} is a calibration: it has no stream to watch; its result is at /api/calibrations/${id}.`);
    return null;
  }
  return job;
}

/** A line in the watch box (and the box shown, without a link). */
export function note(text) {
  $('watch').hidden = false;
  $('watch-share').hidden = true;
  $('watch-note').textContent = text;
}

/** The watch box for the run on screen: its link when it is a job on the server; else hidden,
 *  unless it says why a watch link did not open (that line stays until there is a link). */
export function showWatch(run) {
  const box = $('watch');
  if (!run || run.source !== 'server' || !run.jobId) {
    if (!$('watch-share').hidden) box.hidden = true;
    return;
  }
  box.hidden = false;
  $('watch-share').hidden = false;
  $('watch-link').value = watchLink(run);
  $('watch-note').textContent = run.watchOnly
    ? `watching job ${String(run.jobId).slice(0, 8)}: ■ stops watching; the job goes on on the server`
    : 'anyone who opens this link on this server watches the job with you';
}

/** The copy button: the clipboard where the browser offers it (a secure context: https or
 *  localhost), else the field selected for Ctrl+C (a class on http://<lab machine>:8080). */
export function wireWatch() {
  const field = $('watch-link');
  field.addEventListener('focus', () => field.select());
  $('watch-copy').onclick = async () => {
    try {
      if (!navigator.clipboard || !window.isSecureContext) throw new Error('no clipboard');
      await navigator.clipboard.writeText(field.value);
      $('watch-note').textContent = 'link copied';
    } catch (_) {
      field.focus();
      field.select();
      $('watch-note').textContent = 'the link is selected: press Ctrl+C (⌘C) to copy it';
    }
  };
}
