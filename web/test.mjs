// Loads a Cairn recording in the Rerun web viewer in headless Chromium and fails on any console
// error or page error: `node test.mjs FILE.rrd [SCREENSHOT.png]`.
import { chromium } from "playwright-core";
import { serve } from "./serve.mjs";

const [recording, screenshot] = process.argv.slice(2);
// The least of the screenshot that must be the recording's colour. The sample scenes'
// recording shows 1.9 % saturated pixels in 488 colours (of 4096 bins), the viewer with nothing
// to draw 0.02 % in 51.
const MIN_SATURATED = 0.01;
const MIN_COLOURS = 300;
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
    const shot = await page.screenshot(screenshot ? { path: screenshot } : {});
    // What is drawn, not that a canvas exists: the viewer's own chrome is grey, and the
    // recording's colour images, heatmaps and boxes are what put saturated colour on screen.
    const drawn = await page.evaluate(async (png) => {
      const image = new Image();
      image.src = `data:image/png;base64,${png}`;
      await image.decode();
      const canvas = document.createElement("canvas");
      canvas.width = image.width;
      canvas.height = image.height;
      const context = canvas.getContext("2d");
      context.drawImage(image, 0, 0);
      const data = context.getImageData(0, 0, canvas.width, canvas.height).data;
      let saturated = 0;
      const colours = new Set();
      for (let i = 0; i < data.length; i += 4) {
        const [r, g, b] = [data[i], data[i + 1], data[i + 2]];
        if (Math.max(r, g, b) - Math.min(r, g, b) > 60) saturated += 1;
        colours.add(((r >> 4) << 8) | ((g >> 4) << 4) | (b >> 4));
      }
      return { saturated: saturated / (data.length / 4), colours: colours.size };
    }, shot.toString("base64"));
    console.log(
      `drawn: ${(100 * drawn.saturated).toFixed(1)} % saturated pixels, ${drawn.colours} colours`,
    );
    if (drawn.saturated < MIN_SATURATED || drawn.colours < MIN_COLOURS) {
      errors.push(
        `the viewer shows no recording: ${(100 * drawn.saturated).toFixed(2)} % saturated ` +
          `pixels (at least ${100 * MIN_SATURATED} %), ${drawn.colours} colours (at least ${MIN_COLOURS})`,
      );
    }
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
