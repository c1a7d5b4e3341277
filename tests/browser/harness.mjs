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

/** Debian's headless chromium (`--no-sandbox`: CI runs as root), never a downloaded one. */
export function launchChromium() {
  return chromium.launch({
    executablePath: process.env.CHROMIUM ?? '/usr/bin/chromium',
    headless: true,
    args: ['--no-sandbox', '--disable-dev-shm-usage', '--disable-background-networking', '--disable-component-update', '--no-first-run'],
  });
}

/** Headless chromium with one page open at `origin`. */
export async function openPage(origin) {
  const browser = await launchChromium();
  const page = await browser.newPage();
  const log = [];
  page.on('console', (m) => log.push(`[${m.type()}] ${m.text()}`));
  page.on('pageerror', (e) => log.push(`[pageerror] ${e.message}`));
  await page.goto(`${origin}/`);
  return { browser, page, log, version: browser.version() };
}

/**
 * A small test runner: `test(name, body)` runs one test, printing ok or FAIL with the error and
 * `context()` (logs); `finish(what)` prints the summary and exits 1 when any test failed.
 */
export function testRunner(context = () => '') {
  let failures = 0;
  return {
    async test(name, body) {
      try {
        await body();
        console.log(`ok   ${name}`);
      } catch (e) {
        failures += 1;
        console.log(`FAIL ${name}\n${e.stack ?? e}\n${await context()}`);
      }
    },
    finish(what) {
      if (failures) {
        console.log(`${failures} ${what} test(s) failed`);
        process.exit(1);
      }
      console.log(`all ${what} tests passed`);
    },
  };
}
