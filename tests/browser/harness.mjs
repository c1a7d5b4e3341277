// Shared by the browser tests and benchmarks: a static server over the package, the fixtures
// and a work directory, and headless Debian chromium driven by playwright-core (never a
// downloaded browser).
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';
import { serve as serveWith } from '../../scripts/static-server.mjs';

export const root = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');

/** Serve `mounts` ({ '/pkg/': dir, ... }) on a free localhost port (a secure context), with the
 * page's Content-Security-Policy when `csp` is true. */
export function serve(mounts, { csp = false } = {}) {
  return csp ? serveWith(mounts) : serveWith(mounts, { csp: null });
}

/** Headless chromium (`--no-sandbox`: CI runs as root) with one page open at `origin`. */
export async function openPage(origin) {
  const executablePath = process.env.CHROMIUM ?? '/usr/bin/chromium';
  const browser = await chromium.launch({
    executablePath,
    headless: true,
    args: ['--no-sandbox', '--disable-dev-shm-usage', '--disable-background-networking', '--disable-component-update', '--no-first-run'],
  });
  const page = await browser.newPage();
  const log = [];
  page.on('console', (m) => log.push(`[${m.type()}] ${m.text()}`));
  page.on('pageerror', (e) => log.push(`[pageerror] ${e.message}`));
  await page.goto(`${origin}/`);
  return { browser, page, log, version: browser.version() };
}
