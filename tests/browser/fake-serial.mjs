// Fake Web Serial for the page's tests and benchmarks, installed with page.addInitScript before
// the page's scripts run (so it is serialised: no closures over this module). requestPort hands out the ports the test
// queued with window.__queuePort(spec). CLI ports answer each line as `answer(line)` says; data
// ports replay byte files in random-size chunks, pausing at `gate` until window.__release().
export const fakeSerial = () => {
  const queue = [];
  window.__ports = [];
  window.__queuePort = (spec) => queue.push(spec);
  let release;
  window.__gate = new Promise((r) => { release = r; });
  window.__release = () => release();
  let seed = 7;
  const rand = () => { seed = (seed * 1103515245 + 12345) & 0x7fffffff; return seed / 0x7fffffff; };
  class FakePort {
    constructor(spec) { this.spec = spec; this.written = []; this.closed = false; window.__ports.push(this); }
    async open(options) {
      this.options = options;
      const spec = this.spec;
      let pending = [];
      let wake = null;
      const push = (bytes) => { pending.push(bytes); wake?.(); };
      this.readable = new ReadableStream({
        pull: async (controller) => {
          if (spec.kind === 'data') {
            for (const [k, url] of spec.files.entries()) {
              if (k > 0) await window.__gate;
              const bytes = new Uint8Array(await (await fetch(url)).arrayBuffer());
              // At `rate` bytes/s in 100 ms slices (a real link), else in random-size chunks.
              for (let o = 0; o < bytes.length;) {
                const n = spec.rate ? Math.round(spec.rate / 10) : 1 + Math.floor(rand() * 9000);
                controller.enqueue(bytes.slice(o, o + n));
                o += n;
                await new Promise((r) => setTimeout(r, spec.rate ? 100 : 2));
              }
            }
            controller.close();
            return;
          }
          while (pending.length === 0) await new Promise((r) => { wake = r; });
          controller.enqueue(pending.shift());
        },
      });
      const decoder = new TextDecoder();
      let text = '';
      this.writable = new WritableStream({
        write: (chunk) => {
          text += decoder.decode(chunk);
          const lines = text.split('\n');
          text = lines.pop();
          for (const line of lines) {
            this.written.push(line);
            // The radar echoes, answers, then prompts; the answer may come split in two.
            const answer = spec.answer(line);
            const reply = new TextEncoder().encode(`${line}\r\n${answer}\r\nmmwDemo:/>`);
            push(reply.slice(0, 5));
            push(reply.slice(5));
          }
        },
      });
    }
    async close() { this.closed = true; }
  }
  const answers = {
    done: () => 'Done',
    errorOnProfile: (line) => (line.startsWith('profileCfg') ? 'Error -1' : 'Done'),
  };
  Object.defineProperty(navigator, 'serial', {
    value: { requestPort: async () => { const s = queue.shift(); if (!s) throw new DOMException('No port selected by the user.', 'NotFoundError'); return new FakePort({ ...s, answer: answers[s.answer] ?? (() => 'Done') }); }, getPorts: async () => [] },
  });
  // Long tasks on the main thread, from the start.
  window.__longTasks = [];
  new PerformanceObserver((list) => { for (const e of list.getEntries()) window.__longTasks.push({ start: e.startTime, duration: e.duration }); }).observe({ type: 'longtask', buffered: true });
};

