// Talking to the annotate server: JSON requests, and the save queue that keeps edits in order.

export class ApiError extends Error {
  constructor(status, body) {
    super(body && body.error ? body.error : `HTTP ${status}`);
    this.status = status;
    this.body = body;
  }
}

export async function request(method, url, body) {
  const init = { method, headers: {} };
  if (method !== 'GET') {
    init.headers['Content-Type'] = 'application/json';
    init.body = JSON.stringify(body === undefined ? {} : body);
  }
  const res = await fetch(url, init);
  const text = await res.text();
  let data = null;
  try { data = text ? JSON.parse(text) : null; } catch { data = { error: text }; }
  if (!res.ok) throw new ApiError(res.status, data);
  return data;
}

// Frames waiting to be saved are merged by index and sent one request at a time, in order.
// onState(state, error) gets 'saving', 'saved' or 'error'.
export class SaveQueue {
  constructor(getFrame, onState, onSaved) {
    this.getFrame = getFrame;
    this.onState = onState;
    this.onSaved = onSaved;
    this.pending = new Set();
    this.running = null;
  }

  push(indices) {
    for (const i of indices) this.pending.add(i);
    if (!this.running) this.running = this.drain();
    return this.running;
  }

  async drain() {
    try {
      while (this.pending.size) {
        const frames = {};
        for (const i of this.pending) frames[i] = this.getFrame(i);
        this.pending.clear();
        this.onState('saving');
        try {
          const res = await request('PUT', '/api/frames', { frames });
          this.onSaved(res.frames);
        } catch (err) {
          this.onState('error', err);
          this.pending.clear();
          return;
        }
      }
      this.onState('saved');
    } finally {
      this.running = null;
    }
  }
}
