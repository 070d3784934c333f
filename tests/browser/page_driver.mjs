// Opens the driver display in headless Chromium (the system's, through playwright-core)
// and answers one JSON command per stdin line with one JSON line on stdout:
//   {"cmd": "read"}                      -> the texts the driver sees
//   {"cmd": "click", "id": "units"}      -> clicks a button
//   {"cmd": "reload"}                    -> reloads the page (localStorage survives)
//   {"cmd": "shot", "path": "x.png"}     -> saves a screenshot
//   {"cmd": "quit"}
// Usage: node page_driver.mjs URL [CHROMIUM] (default /usr/bin/chromium).
import { chromium } from "playwright-core";
import { mkdtempSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join } from "node:path";
import { createInterface } from "node:readline";

const [url, exe = process.env.CHROMIUM || "/usr/bin/chromium"] = process.argv.slice(2);
const profile = mkdtempSync(join(tmpdir(), "speed-advisor-chromium-"));
const context = await chromium.launchPersistentContext(profile, {
  executablePath: exe,
  headless: true,
  viewport: { width: 1280, height: 800 },
  args: [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
  ],
});
const page = context.pages()[0] || (await context.newPage());
const errors = [];
page.on("pageerror", (e) => errors.push(String(e)));
page.on("console", (m) => { if (m.type() === "error") errors.push(m.text()); });
await page.goto(url);

const IDS = ["status", "conn", "advised", "advised-unit", "current", "cue", "dist", "ttg", "arrival",
  "reachable", "e-seg", "e-typ", "saving", "saved", "alert", "units", "theme"];

async function read() {
  return page.evaluate((ids) => {
    const out = {};
    for (const id of ids) out[id] = document.getElementById(id).textContent.trim();
    out.alertClass = document.getElementById("alert").className;
    out.cueClass = document.getElementById("cue").className;
    out.theme = document.documentElement.dataset.theme;
    const c = document.getElementById("chart");
    const g = c.getContext("2d").getImageData(0, 0, c.width, c.height).data;
    let inked = 0;
    for (let i = 3; i < g.length; i += 4 * 16) if (g[i] > 0) inked++;
    out.chartInked = inked;
    out.bodyText = document.body.innerText;
    return out;
  }, IDS);
}

const rl = createInterface({ input: process.stdin });
for await (const line of rl) {
  let reply;
  try {
    const c = JSON.parse(line);
    if (c.cmd === "read") reply = await read();
    else if (c.cmd === "click") { await page.click(`#${c.id}`); reply = {}; }
    else if (c.cmd === "reload") { await page.reload(); await page.waitForTimeout(300); reply = {}; }
    else if (c.cmd === "shot") { await page.screenshot({ path: c.path }); reply = {}; }
    else if (c.cmd === "quit") break;
    else reply = { error: `unknown command ${c.cmd}` };
  } catch (e) {
    reply = { error: String(e) };
  }
  reply.errors = errors.splice(0);
  process.stdout.write(JSON.stringify(reply) + "\n");
}
await context.close();
rmSync(profile, { recursive: true, force: true });
