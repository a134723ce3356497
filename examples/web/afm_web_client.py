#!/usr/bin/env python3
"""Drive the instrument through `afm web`'s JSON/HTTP API (docs/web.md) with Python's standard
library only: what a lab's own script needs (MATLAB: webread/webwrite the same endpoints).

  afm_web_client.py --url http://127.0.0.1:8080 status
  afm_web_client.py --url URL --user alice submit JOB.json [--id ID] [--wait] [--out DIR]
  afm_web_client.py --url URL --user alice cancel JOB_ID
  afm_web_client.py --url URL fetch JOB_ID --out DIR

The password of --user is read from the environment variable AFM_WEB_PASSWORD (never from the
command line, where other users of the machine could read it). `submit --wait` follows the job
on the server-sent events of /api/events (status and image lines as they arrive), then fetches
the result and writes every file into --out. The last line printed by `submit --wait` is one JSON
object: {"job_id", "state", "lines", "pixels", "lines_from_events", "lines_total", "files"}.
Exit codes: 0 done, 1 failed / cancelled / an error of the server, 2 bad usage.
"""
import argparse
import http.cookiejar
import json
import os
import sys
import time
import urllib.error
import urllib.parse
import urllib.request


class ApiError(Exception):
    def __init__(self, status, code, message):
        super().__init__(f"HTTP {status} {code}: {message}")
        self.status, self.code = status, code


class Client:
    """One session with `afm web`: a cookie jar for the session cookie, the CSRF token of the
    login, and the server's own origin in the Origin header of every request that changes
    something (the server refuses such requests without both)."""

    def __init__(self, url):
        self.url = url.rstrip("/")
        p = urllib.parse.urlsplit(self.url)
        self.origin = f"{p.scheme}://{p.netloc}"
        self.jar = http.cookiejar.CookieJar()
        self.opener = urllib.request.build_opener(urllib.request.HTTPCookieProcessor(self.jar))
        self.csrf = None

    def request(self, method, path, body=None, raw=False, timeout=60):
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.url + path, data=data, method=method)
        if data is not None:
            req.add_header("Content-Type", "application/json")
        if method != "GET":
            req.add_header("Origin", self.origin)
            if self.csrf:
                req.add_header("X-CSRF-Token", self.csrf)
        try:
            with self.opener.open(req, timeout=timeout) as r:
                payload = r.read()
        except urllib.error.HTTPError as e:
            text = e.read().decode(errors="replace")
            try:
                j = json.loads(text)
                raise ApiError(e.code, j.get("code", "?"), j.get("error", text)) from None
            except ValueError:
                raise ApiError(e.code, "http_error", text[:200]) from None
        return payload if raw else json.loads(payload)

    def login(self, user, password):
        self.csrf = self.request("POST", "/api/login", {"user": user, "password": password})["csrf"]

    def open_events(self, timeout=60):
        """Opens /api/events: every event from now on is received (read them with events())."""
        req = urllib.request.Request(self.url + "/api/events", headers={"Accept": "text/event-stream"})
        return self.opener.open(req, timeout=timeout)

    @staticmethod
    def events(stream):
        """Yields (event name, parsed data) from an open event stream, and ("keep-alive", {})
        for each keep-alive comment."""
        name, data = None, []
        while True:
            line = stream.readline()
            if not line:
                return
            line = line.decode().rstrip("\r\n")
            if line == "":
                if name and data:
                    yield name, json.loads("\n".join(data))
                name, data = None, []
            elif line.startswith(":"):
                yield "keep-alive", {}  # every 15 s of silence: the caller may check its clock
            elif line.startswith("event: "):
                name = line[7:]
            elif line.startswith("data: "):
                data.append(line[6:])


def write_result(c, job_id, out):
    r = c.request("GET", f"/api/jobs/{urllib.parse.quote(job_id)}/result", timeout=120)
    os.makedirs(out, exist_ok=True)
    names = []
    for f in r["files"]:
        name = os.path.basename(f["name"])  # the server refuses other names; never trust a path
        with open(os.path.join(out, name), "wb") as fh:
            fh.write(c.request("GET", f["url"], raw=True, timeout=120))
        names.append(name)
    return r, names


def submit(c, args):
    with open(args.job) as f:
        job = json.load(f)
    body = {"job": job}
    if args.id:
        body["id"] = args.id
    if not args.wait:
        r = c.request("POST", "/api/jobs", body)
        print(f"accepted {r['job_id']} (queue position {r['queue_position']})")
        return 0
    # Open the event stream first, then submit: no line of the job is missed.
    lines = {}
    state, dims = None, (0, 0)
    with c.open_events(timeout=args.timeout) as stream:
        r = c.request("POST", "/api/jobs", body)
        job_id = r["job_id"]
        print(f"accepted {job_id} (queue position {r['queue_position']})", flush=True)
        t0, last_print = time.time(), 0.0
        for name, d in c.events(stream):
            if time.time() - t0 > args.timeout:
                print(f"gave up after {args.timeout} s", file=sys.stderr)
                return 1
            if d.get("job_id") != job_id:
                continue
            if name == "line":
                lines[d["line"]] = d["trace"]
                dims = (d["lines"], d["pixels"])
            elif name == "status":
                state = d["state"]
                if state == "scanning" and time.time() - last_print > 1.0:
                    print(f"  scanning line {d['line']} of {d['lines']}, {len(lines)} lines received", flush=True)
                    last_print = time.time()
                elif state != "scanning":
                    print(f"  {state} {d.get('reason', '')}".rstrip(), flush=True)
            elif name == "result":
                state = d["state"]
            if state in ("done", "failed", "cancelled"):
                break
    if state not in ("done", "failed", "cancelled"):
        print(f"the event stream ended before {job_id} finished", file=sys.stderr)
        return 1
    # The lines as the server assembled them: equal to those the events carried.
    full = c.request("GET", f"/api/jobs/{urllib.parse.quote(job_id)}/lines")
    for row in full["rows"]:
        if row["line"] in lines and lines[row["line"]] != row["trace"]:
            print(f"line {row['line']}: the event and /lines differ", file=sys.stderr)
            return 1
    deadline = time.time() + 60
    while True:  # the final status may come just before the result is held
        try:
            r, names = write_result(c, job_id, args.out or f"out/web/{job_id}")
            break
        except ApiError as e:
            if e.code != "not_finished" or time.time() > deadline:
                raise
            time.sleep(0.5)
    print(json.dumps({"job_id": job_id, "state": r["state"], "lines": dims[0], "pixels": dims[1], "lines_from_events": len(lines),
                      "lines_total": full["received"], "files": sorted(names)}))
    return 0 if r["state"] == "done" else 1


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--url", default="http://127.0.0.1:8080")
    ap.add_argument("--user", help="log in as this user (password: $AFM_WEB_PASSWORD)")
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("status")
    s = sub.add_parser("submit")
    s.add_argument("job")
    s.add_argument("--id")
    s.add_argument("--wait", action="store_true")
    s.add_argument("--out")
    s.add_argument("--timeout", type=float, default=600)
    k = sub.add_parser("cancel")
    k.add_argument("job_id")
    f = sub.add_parser("fetch")
    f.add_argument("job_id")
    f.add_argument("--out")
    args = ap.parse_args()
    c = Client(args.url)
    try:
        if args.user:
            c.login(args.user, os.environ.get("AFM_WEB_PASSWORD", ""))
        if args.cmd == "status":
            st = c.request("GET", "/api/state")
            print(f"instrument {st['instrument']} ({st['mode']})")
            for s in st["services"]:
                print(f"  {s['instrument']:10} {s['service']:15} {s['state']}")
            for j in st["jobs"]:
                print(f"  {j['job_id']:44} {j['state']:10} line {j.get('line', -1)} of {j.get('lines', -1)}")
            return 0
        if args.cmd == "submit":
            return submit(c, args)
        if args.cmd == "cancel":
            r = c.request("DELETE", f"/api/jobs/{urllib.parse.quote(args.job_id)}")
            print(f"{r['job_id']}: {r['state']}")
            return 0 if r["state"] == "cancelled" else 1
        if args.cmd == "fetch":
            r, names = write_result(c, args.job_id, args.out or f"out/web/{args.job_id}")
            print(f"{args.job_id} ({r['state']}): {len(names)} files")
            return 0
    except ApiError as e:
        print(f"afm_web_client: {e}", file=sys.stderr)
        return 1
    except (urllib.error.URLError, OSError) as e:
        print(f"afm_web_client: cannot reach {args.url}: {e}", file=sys.stderr)
        return 1
    return 2


if __name__ == "__main__":
    sys.exit(main())
