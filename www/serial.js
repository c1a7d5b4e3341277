// Web Serial for the TI radar and the turntable: configuring the radar over its CLI port, reading
// its data port and the turntable's port. Everything takes a SerialPort-like object (open, close,
// readable, writable), so the tests replace navigator.serial with fake ports.

/** TI's XDS110 debug probe (the AWR1642 BOOST's USB): both radar ports carry this vendor id. */
export const TI_USB_VENDOR_ID = 0x0451;
/** The radar's CLI (configuration) port. */
export const CLI_BAUD = 115200;
/** The radar's data port. */
export const DATA_BAUD = 921600;
/** The turntable's port (docs/turntable-protocol.md). */
export const TURNTABLE_BAUD = 115200;
/** Web Serial's default buffer is 255 bytes, which overflows at 921600 baud: ask for 64 KiB. */
export const DATA_BUFFER_BYTES = 1 << 16;

/** Whether this browser has Web Serial (Chromium-based desktop and Android; not Safari). */
export function hasWebSerial() {
  return typeof navigator !== 'undefined' && 'serial' in navigator && window.isSecureContext;
}

/** Ask the user for a port (needs a click); `ti` filters on TI's USB vendor id. */
export async function requestPort({ ti = true } = {}) {
  return navigator.serial.requestPort(ti ? { filters: [{ usbVendorId: TI_USB_VENDOR_ID }] } : {});
}

/** The `.cfg` lines the radar's CLI takes: comments (`%`) and blank lines dropped. */
export function configLines(cfgText) {
  return cfgText.split(/\r?\n/).map((l) => l.trim()).filter((l) => l && !l.startsWith('%'));
}

/** Reads text lines from a port's readable stream, however the bytes arrive. */
class LineReader {
  constructor(readable) {
    this.reader = readable.getReader();
    this.decoder = new TextDecoder();
    this.buffer = '';
    this.lines = [];
  }

  /** The next line, or null when the port closed; rejects after `timeoutMs`. */
  async next(timeoutMs) {
    let timer;
    const timeout = new Promise((_, reject) => {
      timer = setTimeout(() => reject(new Error(`no answer from the radar within ${timeoutMs} ms`)), timeoutMs);
    });
    try {
      while (this.lines.length === 0) {
        const { value, done } = await Promise.race([this.reader.read(), timeout]);
        if (done) return null;
        this.buffer += this.decoder.decode(value, { stream: true });
        const parts = this.buffer.split(/\r?\n|\r/);
        this.buffer = parts.pop();
        this.lines.push(...parts.map((l) => l.trim()).filter(Boolean));
      }
      return this.lines.shift();
    } finally {
      clearTimeout(timer);
    }
  }

  release() {
    this.reader.releaseLock();
  }
}

/**
 * Send a `.cfg` to the radar's CLI port (opened here at 115200 baud unless already open), one
 * line at a time, each answered by `Done` (or `Skipped`) before the next; the radar echoes the
 * line and prints a prompt, which are ignored. An `Error` answer stops at that line and rejects
 * with the radar's words. `onLine(line, answer)` reports progress.
 */
export async function sendConfig(port, cfgText, { onLine = () => {}, timeoutMs = 3000, open = true } = {}) {
  if (open) await port.open({ baudRate: CLI_BAUD });
  const writer = port.writable.getWriter();
  const lines = new LineReader(port.readable);
  const encoder = new TextEncoder();
  try {
    for (const [k, line] of configLines(cfgText).entries()) {
      await writer.write(encoder.encode(line + '\n'));
      for (;;) {
        const answer = await lines.next(timeoutMs);
        if (answer === null) throw new Error(`the CLI port closed after line ${k + 1}: ${line}`);
        if (/^Done\b/i.test(answer) || /^Skipped\b/i.test(answer)) {
          onLine(line, answer);
          break;
        }
        if (/^Error\b/i.test(answer) || /\bnot recognized\b/i.test(answer)) {
          throw new Error(`the radar refused line ${k + 1} "${line}": ${answer}`);
        }
        // Anything else is the echo, the prompt or chatter: wait for the answer.
      }
    }
  } finally {
    writer.releaseLock();
    lines.release();
  }
}

/**
 * Read a port until `stop()`: each chunk goes to `onBytes` (awaited, so a slow consumer slows
 * the reads rather than piling chunks up). Returns `{ stop, done }`; `done` settles when the
 * reads end, with the error that ended them if any.
 */
export function pump(port, onBytes) {
  const reader = port.readable.getReader();
  let stopping = false;
  const done = (async () => {
    try {
      for (;;) {
        const { value, done } = await reader.read();
        if (done) return;
        if (value?.length) await onBytes(value);
      }
    } catch (e) {
      if (!stopping) throw e;
    } finally {
      reader.releaseLock();
    }
  })();
  return {
    done,
    async stop() {
      stopping = true;
      await reader.cancel().catch(() => {});
      await done.catch(() => {});
    },
  };
}

/** Open a port for streaming: the data port at 921600 baud with a 64 KiB buffer, or the turntable. */
export async function openStream(port, baudRate) {
  await port.open({ baudRate, bufferSize: DATA_BUFFER_BYTES });
}

/** Close a port, whatever state its streams are in (a page must never leave one "already open"). */
export async function closePort(port) {
  try {
    await port.close();
  } catch {
    // already closed, or its streams are still locked by a stopped pump: nothing more to do
  }
}

/**
 * What the data port has to carry per frame for the out-of-box demo's azimuth static heatmap
 * (TLV 4: every virtual antenna's zero-Doppler range FFT, int16 I and Q, per range bin) plus the
 * frame header and TLV headers, and whether 921600 baud carries it at the configured frame rate
 * (8 data bits + start + stop per byte: 92 160 bytes/s).
 */
export function uartBudget(config) {
  const rx = popcount(config.rx_mask ?? 0);
  const tx = new Set(config.chirp_tx ?? []).size || popcount(config.tx_mask ?? 0);
  const rangeBins = 2 ** Math.ceil(Math.log2(Math.max(1, config.adc_samples ?? 1)));
  const heatmapBytes = rangeBins * rx * tx * 4;
  const frameBytes = Math.ceil((40 + 8 + heatmapBytes + 8 + 64) / 32) * 32; // header, TLV 4, a few points
  const perSecond = config.frame_period_s > 0 ? 1 / config.frame_period_s : 0;
  const linkBytesPerSecond = DATA_BAUD / 10;
  const maxFps = linkBytesPerSecond / frameBytes;
  return {
    rangeBins, virtualAntennas: rx * tx, frameBytes, framesPerSecond: perSecond, bytesPerSecond: frameBytes * perSecond,
    linkBytesPerSecond, maxFramesPerSecond: maxFps, fits: frameBytes * perSecond <= linkBytesPerSecond,
  };
}

function popcount(v) {
  let n = 0;
  for (let x = v >>> 0; x; x &= x - 1) n++;
  return n;
}
