// Loads a `report.html` written by `land` in headless Chromium, over the
// DevTools protocol, and fails unless the page loads without errors: no
// script exception, no console or network error, every image decoded with a
// non-zero size, the comparison table present.
//
//   node --experimental-websocket tests/external/report_check.mjs out/report.html
//
// Needs Debian's `chromium` (.ci/run installs it); Node 20's experimental
// WebSocket, no npm package.
import { spawn } from "node:child_process";
import { mkdtempSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join, resolve } from "node:path";
import { pathToFileURL } from "node:url";

const report = process.argv[2];
if (!report) {
  console.error("usage: report_check.mjs REPORT.html");
  process.exit(2);
}
const url = pathToFileURL(resolve(report)).href;
const profile = mkdtempSync(join(tmpdir(), "catland-chromium-"));
const browser = spawn(
  process.env.CHROMIUM ?? "/usr/bin/chromium",
  [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    `--user-data-dir=${profile}`,
    "--remote-debugging-port=0",
    "about:blank",
  ],
  { stdio: ["ignore", "ignore", "pipe"] },
);

let finished = false;
function fail(message) {
  if (finished) return;
  finished = true;
  console.error(`report check: ${message}`);
  browser.kill("SIGKILL");
  removeProfile();
  process.exit(1);
}
function removeProfile() {
  try {
    rmSync(profile, { recursive: true, force: true, maxRetries: 5 });
  } catch {
    // A leftover temporary profile is not the page's fault.
  }
}
const timer = setTimeout(() => fail("timed out after 60 s"), 60_000);

// Chromium prints "DevTools listening on ws://…/devtools/browser/<id>".
const browserWs = await new Promise((done) => {
  let text = "";
  browser.stderr.on("data", (chunk) => {
    text += chunk;
    const m = text.match(/DevTools listening on (ws:\/\/\S+)/);
    if (m) done(m[1]);
  });
  browser.on("exit", (code) => fail(`chromium exited (${code}) before it was done:\n${text}`));
});

const ws = new WebSocket(browserWs);
await new Promise((done, reject) => {
  ws.onopen = done;
  ws.onerror = () => reject(new Error("cannot connect to chromium"));
});
let nextId = 1;
const pending = new Map();
const errors = [];
let loaded = null;
const loadedPromise = new Promise((done) => (loaded = done));
ws.onmessage = (event) => {
  const msg = JSON.parse(event.data);
  if (msg.id && pending.has(msg.id)) {
    const { done, reject } = pending.get(msg.id);
    pending.delete(msg.id);
    if (msg.error) reject(new Error(JSON.stringify(msg.error)));
    else done(msg.result);
    return;
  }
  switch (msg.method) {
    case "Runtime.exceptionThrown":
      errors.push(`exception: ${msg.params.exceptionDetails.text}`);
      break;
    case "Runtime.consoleAPICalled":
      if (msg.params.type === "error") errors.push(`console.error: ${JSON.stringify(msg.params.args)}`);
      break;
    case "Log.entryAdded":
      if (msg.params.entry.level === "error") errors.push(`log: ${msg.params.entry.text} ${msg.params.entry.url ?? ""}`);
      break;
    case "Network.loadingFailed":
      errors.push(`network: ${msg.params.errorText}`);
      break;
    case "Page.loadEventFired":
      loaded();
      break;
  }
};
function send(method, params = {}, sessionId) {
  const id = nextId++;
  ws.send(JSON.stringify({ id, method, params, sessionId }));
  return new Promise((done, reject) => pending.set(id, { done, reject }));
}

const { targetId } = await send("Target.createTarget", { url: "about:blank" });
const { sessionId } = await send("Target.attachToTarget", { targetId, flatten: true });
// Events of the session arrive on the same socket, tagged with sessionId.
for (const domain of ["Page", "Runtime", "Log", "Network"]) {
  await send(`${domain}.enable`, {}, sessionId);
}
await send("Page.navigate", { url }, sessionId);
await loadedPromise;
const { result } = await send(
  "Runtime.evaluate",
  {
    returnByValue: true,
    expression: `JSON.stringify({
      title: document.title,
      images: [...document.images].map(i => ({
        alt: i.alt, complete: i.complete, width: i.naturalWidth, height: i.naturalHeight,
        external: !i.src.startsWith("data:"),
      })),
      tables: document.querySelectorAll("table").length,
      rows: document.querySelectorAll("table tr").length,
      links: [...document.querySelectorAll("link[href], script[src]")].length,
    })`,
  },
  sessionId,
);
const page = JSON.parse(result.value);
finished = true;
clearTimeout(timer);
ws.close();
const exited = new Promise((done) => browser.once("exit", done));
browser.kill("SIGKILL");
await exited;
removeProfile();

const problems = errors.map((e) => (e.length > 200 ? `${e.slice(0, 200)}…` : e));
if (page.images.length < 2) problems.push(`only ${page.images.length} images`);
for (const img of page.images) {
  if (!img.complete || img.width === 0 || img.height === 0) problems.push(`image "${img.alt}" did not decode`);
  if (img.external) problems.push(`image "${img.alt}" is not embedded`);
}
if (page.tables < 1 || page.rows < 5) problems.push(`comparison table missing (${page.tables} tables, ${page.rows} rows)`);
if (page.links > 0) problems.push(`${page.links} external stylesheets or scripts`);
if (problems.length) {
  console.error(`report check: ${report}:\n  ${problems.join("\n  ")}`);
  process.exit(1);
}
console.log(
  `report check: ${report} loads in Chromium without errors: "${page.title}", ` +
    `${page.images.length} images decoded, ${page.rows} table rows`,
);
process.exit(0);
