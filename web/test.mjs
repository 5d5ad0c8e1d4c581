// Loads a Cairn recording in the Rerun web viewer in headless Chromium and fails on any console
// error or page error: `node test.mjs FILE.rrd [SCREENSHOT.png]`.
import { chromium } from "playwright-core";
import { serve } from "./serve.mjs";

const [recording, screenshot] = process.argv.slice(2);
if (!recording) {
  console.error("usage: node test.mjs FILE.rrd [SCREENSHOT.png]");
  process.exit(2);
}
const server = await serve(recording);
const url = `http://127.0.0.1:${server.address().port}/`;
const browser = await chromium.launch({
  executablePath: process.env.CHROMIUM ?? "/usr/bin/chromium",
  args: [
    "--no-sandbox",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
    // WebGL on the CPU, for machines without a GPU.
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
  ],
});
const errors = [];
let fetched = false;
try {
  const page = await browser.newPage({ viewport: { width: 1400, height: 860 } });
  page.on("console", (m) => {
    if (m.type() === "error") errors.push(`console: ${m.text()}`);
  });
  page.on("pageerror", (e) => errors.push(`page: ${e.message}`));
  page.on("crash", () => errors.push("the page crashed"));
  page.on("response", (r) => {
    if (r.status() >= 400) errors.push(`http ${r.status()}: ${r.url()}`);
    if (r.url().endsWith("/recording.rrd") && r.status() === 200) fetched = true;
  });
  await page.goto(url);
  await page.waitForFunction(() => window.cairnViewerStarted === true, null, { timeout: 60000 });
  try {
    await page.waitForSelector("canvas", { state: "attached", timeout: 30000 });
  } catch (e) {
    errors.push(`no canvas: ${e.message.split("\n")[0]}`);
  }
  // Give the viewer time to fetch, decode and draw the recording.
  await page.waitForTimeout(8000);
  // A viewer that hangs while drawing (as 0.33.0 does on encoded images) stops answering.
  const size = await Promise.race([
    page.evaluate(() => {
      const c = document.querySelector("canvas");
      return c ? [c.width, c.height] : [0, 0];
    }),
    new Promise((resolve) => setTimeout(() => resolve(null), 20000)),
  ]).catch(() => null);
  if (size === null) {
    errors.push("the page stopped responding after the recording loaded");
  } else {
    if (size[0] < 100 || size[1] < 100) errors.push(`canvas is only ${size[0]} x ${size[1]}`);
    if (screenshot) await page.screenshot({ path: screenshot });
  }
  if (!fetched) errors.push("the viewer never fetched the recording");
} catch (e) {
  errors.push(`the test could not finish: ${e.message.split("\n")[0]}`);
} finally {
  await browser.close();
  server.close();
}
if (errors.length) {
  console.error(`${errors.length} errors:\n${errors.join("\n")}`);
  process.exit(1);
}
console.log(`the web viewer opened ${recording} without errors`);
