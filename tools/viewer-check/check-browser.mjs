// Opens live.html in headless Chromium on a gateway's live view and prints
// the page's report as JSON; exits 1 on any problem. Like check-live.mjs it
// prints `subscribed` on standard error once the page has subscribed.
//
//   node tools/viewer-check/check-browser.mjs ws://127.0.0.1:8765 SECONDS
//
// Chromium is driven over the DevTools protocol (its pipe-free form: a
// debugging port chosen by Chromium, read from its log), so the page runs
// in real time with the browser's own WebSocket; $CHROMIUM names the binary
// (default `chromium`).

import { spawn } from "node:child_process";
import { mkdtempSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import WebSocket from "ws";

const [url, seconds] = [process.argv[2], Number(process.argv[3] ?? 3)];
if (!url || !(seconds > 0)) {
  console.error("usage: check-browser.mjs ws://HOST:PORT SECONDS");
  process.exit(2);
}

const page = new URL("./live.html", import.meta.url);
page.searchParams.set("url", url);
page.searchParams.set("seconds", String(seconds));
const profile = mkdtempSync(join(tmpdir(), "tactile-chromium-"));
const browser = spawn(
  process.env.CHROMIUM ?? "chromium",
  [
    "--headless=new",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-dev-shm-usage",
    "--no-first-run",
    "--remote-debugging-port=0",
    `--user-data-dir=${profile}`,
    "about:blank",
  ],
  { stdio: ["ignore", "ignore", "pipe"] },
);
const done = async (code, report) => {
  console.log(JSON.stringify(report));
  if (browser.exitCode === null && browser.signalCode === null) {
    const exited = new Promise((resolve) => browser.once("exit", resolve));
    browser.kill("SIGKILL");
    await exited;
  }
  // Best effort: the report is out, and a leftover profile is only a temp dir.
  try {
    rmSync(profile, { recursive: true, force: true, maxRetries: 5 });
  } catch {}
  process.exit(code);
};
setTimeout(() => done(1, { errors: ["no report in time"] }), (seconds + 30) * 1000);

const endpoint = await new Promise((resolve, reject) => {
  let log = "";
  browser.stderr.on("data", (chunk) => {
    log += chunk;
    const found = log.match(/DevTools listening on (ws:\/\/\S+)/);
    if (found) resolve(found[1]);
  });
  browser.on("exit", (code) => reject(new Error(`chromium exited (${code}): ${log}`)));
}).catch((e) => done(1, { errors: [e.message] }));

const devtools = new WebSocket(endpoint);
await new Promise((resolve) => devtools.once("open", resolve));
let nextId = 0;
const pending = new Map();
devtools.on("message", (data) => {
  const message = JSON.parse(data);
  pending.get(message.id)?.(message);
});
const call = (method, params = {}, sessionId = undefined) =>
  new Promise((resolve) => {
    const id = ++nextId;
    pending.set(id, resolve);
    devtools.send(JSON.stringify({ id, method, params, sessionId }));
  });

const { result: target } = await call("Target.createTarget", { url: page.href });
const { result: session } = await call("Target.attachToTarget", {
  targetId: target.targetId,
  flatten: true,
});
let subscribed = false;
for (;;) {
  await new Promise((resolve) => setTimeout(resolve, subscribed ? 250 : 20));
  const { result } = await call(
    "Runtime.evaluate",
    {
      expression:
        "JSON.stringify({ subscribed: !!window.tactileSubscribed, report: window.tactileReport ?? null })",
    },
    session.sessionId,
  );
  const value = result?.result?.value;
  if (!value) continue;
  const state = JSON.parse(value);
  if (state.subscribed && !subscribed) {
    subscribed = true;
    console.error("subscribed");
  }
  if (state.report) {
    await done(state.report.errors.length === 0 ? 0 : 1, state.report);
  }
}
