// A static server for the page and one recording: `node serve.mjs FILE.rrd [PORT]`, then open
// http://127.0.0.1:PORT/. The web viewer imports "./re_viewer" without its extension, as
// bundlers allow; the server resolves such paths to the .js file.
import { createServer } from "node:http";
import { readFile, stat } from "node:fs/promises";
import { extname, join, normalize } from "node:path";
import { fileURLToPath } from "node:url";

const root = fileURLToPath(new URL(".", import.meta.url));
const types = {
  ".html": "text/html",
  ".js": "text/javascript",
  ".wasm": "application/wasm",
  ".rrd": "application/octet-stream",
  ".map": "application/json",
};

async function exists(path) {
  try {
    return (await stat(path)).isFile();
  } catch {
    return false;
  }
}

export function serve(recording, port = 0) {
  const server = createServer(async (req, res) => {
    const url = new URL(req.url, "http://localhost");
    let path;
    if (url.pathname === "/recording.rrd") {
      path = recording;
    } else {
      path = join(root, normalize(url.pathname === "/" ? "/index.html" : url.pathname));
      if (!path.startsWith(root)) {
        res.writeHead(403).end();
        return;
      }
      if (!(await exists(path)) && (await exists(path + ".js"))) {
        path += ".js";
      }
    }
    try {
      const body = await readFile(path);
      res.writeHead(200, { "content-type": types[extname(path)] ?? "application/octet-stream" });
      res.end(body);
    } catch {
      res.writeHead(404).end();
    }
  });
  return new Promise((resolve) => server.listen(port, "127.0.0.1", () => resolve(server)));
}

if (process.argv[1] === fileURLToPath(import.meta.url)) {
  const [recording, port] = process.argv.slice(2);
  if (!recording) {
    console.error("usage: node serve.mjs FILE.rrd [PORT]");
    process.exit(2);
  }
  const server = await serve(recording, Number(port ?? 8080));
  console.log(`http://127.0.0.1:${server.address().port}/`);
}
