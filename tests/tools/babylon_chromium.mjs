// A real engine in a real browser: serves a GLB on localhost to headless Chromium running
// Babylon.js (babylon_page.mjs, WebGL through SwiftShader: no GPU needed), saves a screenshot
// and prints as JSON what the engine loaded, level by level, plus the byte ranges it asked for.
// Chromium is driven through puppeteer-core (installed by scripts/install-deps.sh).
// Usage: node babylon_chromium.mjs NODE_MODULES_DIR CHROMIUM FILE.glb SCREENSHOT.png
import { createReadStream, readFileSync, statSync } from 'fs';
import { createServer } from 'http';
import path from 'path';
import { fileURLToPath, pathToFileURL } from 'url';

const [modules, chromium, glbPath, screenshotPath] = process.argv.slice(2);
const here = path.dirname(fileURLToPath(import.meta.url));
const puppeteer = (await import(pathToFileURL(path.join(modules, 'puppeteer-core/lib/esm/puppeteer/puppeteer-core.js')).href)).default;

const page = `<!DOCTYPE html>
<html><head><meta charset="utf-8"><link rel="icon" href="data:,">
<script type="importmap">{"imports": {
  "@babylonjs/core/": "/node_modules/@babylonjs/core/",
  "@babylonjs/loaders/": "/node_modules/@babylonjs/loaders/"}}</script>
<style>body { margin: 0 } canvas { width: 640px; height: 480px; display: block }</style>
</head><body><canvas id="view" width="640" height="480"></canvas>
<script>addEventListener('load', () => import('/page.mjs'))</script></body></html>`;

const types = { '.js': 'text/javascript', '.mjs': 'text/javascript', '.json': 'application/json', '.wasm': 'application/wasm' };
const glbRanges = [];  // what the loader fetched of the GLB, in order

// Serves the page, its script, Babylon's modules and the GLB (with HTTP range requests, which
// the loader uses to fetch one level at a time). Nothing outside those is reachable.
function serve(request, response) {
  const url = new URL(request.url, 'http://localhost');
  if (url.pathname === '/') return response.writeHead(200, { 'Content-Type': 'text/html' }).end(page);
  if (url.pathname === '/page.mjs')
    return response.writeHead(200, { 'Content-Type': 'text/javascript' }).end(readFileSync(path.join(here, 'babylon_page.mjs')));
  if (url.pathname === '/asset.glb') {
    const size = statSync(glbPath).size;
    const range = /^bytes=(\d+)-(\d+)$/.exec(request.headers.range || '');
    if (!range) {
      glbRanges.push('all');
      response.writeHead(200, { 'Content-Type': 'model/gltf-binary', 'Content-Length': size });
      return createReadStream(glbPath).pipe(response);
    }
    const start = Number(range[1]);
    const end = Math.min(Number(range[2]), size - 1);
    if (start > end) return response.writeHead(416, { 'Content-Range': `bytes */${size}` }).end();
    glbRanges.push(`${start}-${end}`);
    response.writeHead(206, {
      'Content-Type': 'model/gltf-binary', 'Content-Length': end - start + 1, 'Content-Range': `bytes ${start}-${end}/${size}`,
    });
    return createReadStream(glbPath, { start, end }).pipe(response);
  }
  const root = path.resolve(modules);
  const file = path.resolve(root, '.' + decodeURIComponent(url.pathname).replace(/^\/node_modules/, ''));
  if (!url.pathname.startsWith('/node_modules/') || !file.startsWith(root + path.sep))
    return response.writeHead(404).end();
  try {
    const body = readFileSync(file);
    response.writeHead(200, { 'Content-Type': types[path.extname(file)] || 'application/octet-stream' }).end(body);
  } catch {
    response.writeHead(404).end();
  }
}

const server = createServer(serve);
await new Promise((resolve) => server.listen(0, '127.0.0.1', resolve));
const origin = `http://127.0.0.1:${server.address().port}`;

const browser = await puppeteer.launch({
  executablePath: chromium,
  headless: true,
  timeout: 90000,  // a busy 2-core machine can take a while to start it
  // Root has no user namespace sandbox here; WebGL runs on SwiftShader, Chromium's CPU renderer.
  args: ['--no-sandbox', '--use-angle=swiftshader', '--enable-unsafe-swiftshader', '--ignore-gpu-blocklist'],
});
let exitCode = 0;
try {
  const tab = await browser.newPage();
  const pageErrors = [];
  tab.on('pageerror', (error) => pageErrors.push(String(error.message || error)));
  tab.on('console', (message) => { if (message.type() === 'error') pageErrors.push(message.text()); });
  tab.on('response', (response) => { if (response.status() >= 400) pageErrors.push(`${response.status()} ${response.url()}`); });
  await tab.setViewport({ width: 640, height: 480 });
  await tab.goto(`${origin}/?glb=${encodeURIComponent('/asset.glb')}`, { timeout: 90000 });
  await tab.waitForFunction(() => window.meshlodResult !== undefined, { timeout: 120000, polling: 100 });
  const result = await tab.evaluate(() => window.meshlodResult);
  await tab.screenshot({ path: screenshotPath });
  console.log(JSON.stringify({ ...result, glb_requests: glbRanges, page_errors: pageErrors }));
} catch (error) {
  console.error(`babylon_chromium: ${error.message}`);
  exitCode = 1;
} finally {
  await browser.close();
  server.close();
}
process.exit(exitCode);
