// A static file server for the page and the browser tests: localhost only (a secure context, so
// Web Serial works), the right MIME types for modules and wasm, no caching, and the page's
// Content-Security-Policy as a header (a header reaches the Web Worker too; a <meta> tag does not).
// Run: node scripts/static-server.mjs DIR [PORT]   (prints the URL)
import http from 'node:http';
import fs from 'node:fs';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

const types = {
  '.html': 'text/html; charset=utf-8', '.js': 'text/javascript', '.mjs': 'text/javascript', '.css': 'text/css',
  '.wasm': 'application/wasm', '.json': 'application/json', '.png': 'image/png', '.svg': 'image/svg+xml',
};

/** Nothing off the page's origin: scripts, workers, fetches, images and styles from 'self' only;
 * 'wasm-unsafe-eval' lets the module compile, and nothing else is evaluated. */
export const CSP = [
  "default-src 'self'", "script-src 'self' 'wasm-unsafe-eval'", "worker-src 'self'", "connect-src 'self'",
  "img-src 'self' blob: data:", "style-src 'self'", "object-src 'none'", "base-uri 'none'", "form-action 'none'",
].join('; ');

/** Serve `mounts` ({ '/': dir, '/pkg/': dir, ... }) on `port` (0: a free one) of 127.0.0.1. */
export function serve(mounts, { port = 0, csp = CSP } = {}) {
  const roots = Object.fromEntries(Object.entries(mounts).map(([p, d]) => [p, path.resolve(d)]));
  const server = http.createServer((req, res) => {
    let url;
    try {
      url = decodeURIComponent(new URL(req.url, 'http://x').pathname);
    } catch {
      res.writeHead(400).end('bad url');
      return;
    }
    const prefix = Object.keys(roots).filter((p) => url.startsWith(p)).sort((a, b) => b.length - a.length)[0];
    const file = prefix && path.join(roots[prefix], url.slice(prefix.length) || 'index.html');
    if (!file || !file.startsWith(roots[prefix]) || !fs.existsSync(file) || fs.statSync(file).isDirectory()) {
      res.writeHead(404).end('not found');
      return;
    }
    const headers = { 'content-type': types[path.extname(file)] ?? 'application/octet-stream', 'cache-control': 'no-store' };
    if (csp) headers['content-security-policy'] = csp;
    res.writeHead(200, headers);
    fs.createReadStream(file).pipe(res);
  });
  return new Promise((resolve, reject) => {
    server.on('error', reject);
    server.listen(port, '127.0.0.1', () => resolve({ server, origin: `http://127.0.0.1:${server.address().port}` }));
  });
}

if (process.argv[1] === fileURLToPath(import.meta.url)) {
  const [dir, port] = process.argv.slice(2);
  if (!dir) {
    console.error('usage: node scripts/static-server.mjs DIR [PORT]');
    process.exit(2);
  }
  const { origin } = await serve({ '/': dir }, { port: Number(port ?? 8080) });
  console.log(`mmplace page: ${origin}/  (Ctrl-C stops)`);
}
