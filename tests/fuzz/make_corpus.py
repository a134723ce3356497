#!/usr/bin/env python3
"""Writes the seed corpora of tests/fuzz/corpus/<target>/ (committed; run again after a format
change): valid inputs from examples/jobs, profiles/ and tests/data, and hostile ones (deep
nesting, huge numbers, NaN strings, 300-character and '..' paths, FIFO, device and folder names
of the scratch folder /tmp/afm-fuzz-files, see fuzz_support.hpp)."""
import json, os, pathlib

here = pathlib.Path(__file__).resolve().parent
root = here.parent.parent
F = "/tmp/afm-fuzz-files"

def put(target, name, text):
    d = here / "corpus" / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(text.encode() if isinstance(text, str) else text)

def c(doc):
    return json.dumps(doc, separators=(",", ":"))

tiny = {"schema": "afm-job/1", "profile": "thesis-rig", "sample": {"builtin": "si_steps_530"},
        "scan": {"size_um": 2, "lines": 2, "pixels": 16, "speed_um_s": 20}, "setpoint": {"psd_V": 0.1},
        "engage": {"start_gap_nm": 100, "speed_um_s": 5, "settle_s": 0.02},
        "controller": {"name": "i", "params": {"ki": 700}}, "seed": 3}

def with_(doc, path, value):
    d = json.loads(json.dumps(doc))
    cur = d
    for k in path[:-1]:
        cur = cur[k]
    cur[path[-1]] = value
    return d

deep_arr = "[" * 100000 + "]" * 100000
deep_obj = '{"a":' * 20000 + "1" + "}" * 20000
long_name = "p" * 300
hostile_names = [long_name, "../../../../etc/passwd", F + "/fifo.json", F + "/zero.json", F + "/dir.json", F + "/out.json",
                 F + "/../../etc/hostname", "/dev/zero", F + "/" + "d/" * 150 + "x.json", "NaN", ""]

# --- job
jobs = [root / "examples/jobs" / f for f in sorted(os.listdir(root / "examples/jobs"))]
jobs += [root / "tests/data/jobs" / f for f in sorted(os.listdir(root / "tests/data/jobs"))]
for p in jobs:
    put("job", "valid-" + p.stem + ".json", p.read_text())
put("job", "valid-tiny.json", c(tiny))
put("job", "valid-profile-file.json", c(with_(tiny, ["profile"], F + "/profile.json")))
put("job", "valid-height-map.json", c(with_(tiny, ["sample"], {"type": "height_map", "path": F + "/height.txt", "x_size_um": 4, "y_size_um": 4})))
put("job", "valid-options.json", c(with_(tiny, ["options"], {"feedforward": {"gain": 1}, "creep_compensation": {"pole_hz": [1], "zero_hz": [2]}, "record": True})))
put("job", "deep-array.json", deep_arr)
put("job", "deep-object.json", deep_obj)
put("job", "deep-64.json", c(with_(tiny, ["controller", "params"], json.loads('{"a":' * 70 + "1" + "}" * 70))))
put("job", "huge-numbers.json", c(tiny).replace('"lines":2', '"lines":1e308').replace('"pixels":16', '"pixels":1e999'))
put("job", "huge-raster.json", c(with_(with_(tiny, ["scan", "lines"], 100000), ["scan", "pixels"], 100000)))
put("job", "nan-strings.json", c(with_(with_(tiny, ["scan", "size_um"], "NaN"), ["seed"], "Infinity")))
put("job", "seed-big.json", c(tiny).replace('"seed":3', '"seed":18446744073709551616'))
put("job", "seed-negative-zero.json", c(tiny).replace('"seed":3', '"seed":-0.0'))
for i, n in enumerate(hostile_names):
    put("job", "profile-hostile-%02d.json" % i, c(with_(tiny, ["profile"], n)))
    put("job", "height-map-hostile-%02d.json" % i, c(with_(tiny, ["sample"], {"type": "height_map", "path": n, "x_size_um": 4, "y_size_um": 4})))
    put("job", "replay-hostile-%02d.json" % i, c({"schema": "afm-job/1", "replay": {"recording": n}}))
put("job", "replay-rec.json", c({"schema": "afm-job/1", "replay": {"recording": F + "/rec.json"}, "seed": 1}))
put("job", "valid-auto-tune.json", c(with_(tiny, ["auto_tune"], {"delta": 0.3, "speed_fraction": 0.4, "injection": {"duration_s": 4}})))
put("job", "valid-auto-tune-air.json", c(with_(tiny, ["auto_tune"], {"air": True, "frf": "open_loop"})))
put("job", "auto-tune-air-hostile.json", c(with_(tiny, ["auto_tune"], {"air": {"air": [1e308]}, "frf": 7})))
put("job", "auto-tune-hostile.json", c(with_(tiny, ["auto_tune"], {"delta": 1e308, "speed": "NaN", "injection": {"f_max_hz": 1e999, "lines": -1}})))
put("job", "unknown-controller.json", c(with_(tiny, ["controller"], {"name": "nope", "params": {}})))

# --- profile: first line a name or path, the rest a profile document
for p in sorted((root / "profiles").glob("*.json")):
    put("profile", "valid-" + p.stem, p.stem + "\n" + p.read_text())
for i, n in enumerate(hostile_names):
    put("profile", "name-hostile-%02d" % i, n + "\n{}")
put("profile", "file", F + "/profile.json\n" + (root / "profiles/thesis-rig.json").read_text())
put("profile", "deep", "thesis-rig\n" + deep_arr)
put("profile", "comments", "x\n/* c */ {\"base\": \"thesis-rig\" // c\n}")
put("profile", "huge", "x\n" + (root / "profiles/thesis-rig.json").read_text().replace("60000", "1e999"))

# --- recording: line 1 extra columns, line 2 sidecar, the rest the CSV
side = json.loads((root / "tests/data/piezo-hysteresis-150V-1Hz/recording.json").read_text())
rows = (root / "tests/data/piezo-hysteresis-150V-1Hz/recording.csv").read_text().splitlines()[:300]
side_csv = dict(side, data="data.csv")
put("recording", "valid-piezo", "\n" + c(side_csv) + "\n" + "\n".join(rows) + "\n")
put("recording", "valid-time", "t_s\n" + c(dict(side_csv, time="t_s")) + "\n" + "\n".join(rows) + "\n")
put("recording", "valid-profile-nominal", "\n" + c(dict(side_csv, nominal={"profile": "thesis-rig"})) + "\n" + "\n".join(rows) + "\n")
for i, n in enumerate(["/dev/zero", "../fifo.json", "../dir.json", "../out.json", "../zero.json", long_name, "../../../etc/passwd", ""]):
    put("recording", "data-hostile-%02d" % i, "\n" + c(dict(side, data=n)) + "\n" + "\n".join(rows[:80]) + "\n")
put("recording", "nan-rows", "\n" + c(side_csv) + "\n" + rows[0] + "\n" + "\n".join("%d,nan,inf" % i for i in range(100)) + "\n")
put("recording", "huge-rows", "\n" + c(side_csv) + "\n" + rows[0] + "\n" + "\n".join("%d,1e999,-1e308" % i for i in range(100)) + "\n")
put("recording", "time-backwards", "t_s\n" + c(dict(side_csv, time="t_s")) + "\n" + rows[0] + "\n" + "\n".join("%g,1,2" % (-i) for i in range(100)) + "\n")
put("recording", "rate-nan", "\n" + c(side_csv).replace("5000.0", '"NaN"') + "\n" + "\n".join(rows) + "\n")
put("recording", "deep-nominal", "\n" + c(side_csv).replace('"nominal":{', '"nominal":' + '{"a":' * 70 + "{") + "}" * 70 + "\n")
put("recording", "extra-missing", "nope,x_um\n" + c(side_csv) + "\n" + "\n".join(rows) + "\n")

# --- command handlers: one message per line, tab-separated fields
T = "\t"
tj = c(tiny)
put("scan_handlers", "lifecycle", "\n".join([
    "submit" + T + "job-1" + T + "alice" + T + tj, "submit" + T + "job-1" + T + "alice" + T + tj,
    "submit" + T + "job-1" + T + "bob" + T + c(with_(tiny, ["seed"], 4)), "list" + T, "result" + T + "job-1",
    "start", "line" + T + "0", "result" + T + "job-1", "line" + T + "1", "finish" + T + "0" + T + "0" + T + "done",
    "result" + T + "job-1", "submit" + T + "job-1" + T + "alice" + T + tj, "list" + T + "job-1"]))
put("scan_handlers", "queue-full", "\n".join(["submit" + T + "j%d" % i + T + "c" + T + c(with_(tiny, ["seed"], i)) for i in range(7)] + ["list" + T]))
put("scan_handlers", "cancel-restart", "\n".join([
    "submit" + T + "a" + T + "c" + T + tj, "submit" + T + "b" + T + "c" + T + tj, "cancel" + T + "a", "start",
    "restart", "list" + T, "start", "cancel" + T + "b", "finish" + T + "2" + T + "1" + T + "cancelled", "submit" + T + "a" + T + "c" + T + tj]))
put("scan_handlers", "disk-full", "\n".join([
    "disk" + T + "1", "submit" + T + "a" + T + "c" + T + tj, "disk" + T + "0", "submit" + T + "a" + T + "c" + T + tj, "start",
    "disk" + T + "1", "line" + T + "0", "finish" + T + "1" + T + "1" + T + "disk full", "disk" + T + "0", "result" + T + "a"]))
put("scan_handlers", "hostile", "\n".join([
    "submit" + T + "../x" + T + "c" + T + tj, "submit" + T + "p" * 300 + T + "c" + T + tj, "submit" + T + "d" + T + "c" + T + deep_arr[:20000],
    "submit" + T + "e" + T + "c" + T + c(with_(tiny, ["profile"], long_name)), "submit" + T + "f" + T + "c" + T + c(with_(tiny, ["profile"], F + "/fifo.json")),
    "submit" + T + "g" + T + "c" * 300 + T + tj, "submit" + T + "h" + T + "c" + T + "NaN", "result" + T + "../../etc", "list" + T + "../x"]))
put("plant_handlers", "runs", "\n".join(
    ["run" + T + "run-%d" % i + T + "0" + T + "0" + T + tj for i in range(6)] + ["cancel" + T + "run-2", "next", "next", "cancel" + T + "run-9"] + ["next"] * 5))
xp = c({"job": tiny, "injection": {"kind": "noise", "duration_s": 0.1}, "record_dir": F + "/data/recordings"})
xp_step = c({"job": tiny, "injection": {"kind": "step", "amplitude_V": 0.5, "step_at_s": 0.05, "ramp_s": 0.01, "duration_s": 0.1, "record_block": 60},
             "record_dir": F + "/data/recordings"})
xp_hostile = c({"job": tiny, "injection": {"kind": "step", "amplitude_V": 1e308, "step_at_s": -1, "record_block": 1e9}, "record_dir": F + "/data/recordings"})
ap = c({"job": tiny, "record_dir": F + "/data/recordings"})
put("plant_handlers", "approach", "\n".join([
    "run" + T + "a-1" + T + "2" + T + "0" + T + ap, "next",
    "run" + T + "a-2" + T + "2" + T + "0" + T + ap.replace(F + "/data/recordings", F + "/data/../../../etc"), "next",
    "run" + T + "a-3" + T + "2" + T + "0" + T + ap.replace(F + "/data/recordings", "relative"), "next",
    "run" + T + "a-4" + T + "2" + T + "0" + T + c({"job": tiny, "record_dir": F + "/data/recordings", "extra": 1}), "next",
    "run" + T + "a-5" + T + "2" + T + "0" + T + c({"job": {"replay": {"recording": F + "/rec.json"}, "schema": "afm-job/1"}, "record_dir": F + "/data/recordings"}), "next"]))
put("plant_handlers", "experiment", "\n".join([
    "run" + T + "x-1" + T + "1" + T + "0" + T + xp, "next",
    "run" + T + "x-2" + T + "1" + T + "2" + T + xp.replace(F + "/data/recordings", F + "/data/../../../etc"), "next",
    "run" + T + "x-3" + T + "1" + T + "0" + T + xp.replace(F + "/data/recordings", "relative"), "next",
    "run" + T + "x-4" + T + "7" + T + "9" + T + xp, "next",
    "run" + T + "x-5" + T + "1" + T + "0" + T + xp_step, "next",
    "run" + T + "x-6" + T + "1" + T + "0" + T + xp_hostile, "next",
    "run" + T + "../x" + T + "0" + T + "0" + T + tj, "next", "run" + T + "d" + T + "0" + T + "0" + T + deep_arr[:20000], "next"]))
ctl = [c({"name": "i", "params": {"ki": 700}}), c({"name": "pi", "params": {"kp": 0.1, "ki": 500}}), c({"name": "pid", "params": {"kp": 0.1, "ki": 500, "kd": 1e-6}}),
       c({"name": "nope", "params": {}}), c({"name": "i", "params": {"ki": "NaN"}}), c({"name": "i", "params": {"ki": 1e308}})]
frames = ["frame" + T + a + T + "0.1" + T + p + T + x for a, p, x in
          [("0.05", "1", "0.5"), ("nan", "1", "nan"), ("inf", "2", "0"), ("-inf", "3", "1"), ("1e308", "1", "2"), ("-1e308", "0", "-1"), ("0.1", "1", "0.25")]]
put("controller_handlers", "arm-frames", "\n".join(["arm" + T + "run-1" + T + "1.6666666666666667e-05" + T + "4096" + T + ctl[0]] + frames))
for i, s in enumerate(ctl):
    put("controller_handlers", "arm-%d" % i, "\n".join(["arm" + T + "r" + T + "1.6666666666666667e-05" + T + "65536" + T + s] + frames))
put("controller_handlers", "periods", "\n".join("arm" + T + "r" + T + p + T + "100" + T + ctl[1] for p in ["0", "-1", "nan", "inf", "1", "1e-300", "0.5"]) + "\n" + "\n".join(frames))
put("controller_handlers", "select", "\n".join(["select" + T + "0.1" + T + ctl[1], "select" + T + "10" + T + ctl[1], "arm" + T + "r" + T + "1e-5" + T + "10" + T, "select" + T + "nan" + T + ctl[3],
                                                "select" + T + "10" + T + deep_arr[:5000], "arm" + T + "r" + T + "1e-5" + T + "4294967295" + T] + frames))
put("tuner_handlers", "doctor", "\n".join([
    "tune" + T + "req-1" + T + "0" + T + c({"recording": F + "/rec.json"}),
    "tune" + T + "req-2" + T + "0" + T + c({"recording": F + "/rec.json", "options": {"max_effects": 2, "candidates": ["creep"]}, "nominal": {"profile": "thesis-rig"}}),
    "tune" + T + "req-3" + T + "0" + T + c({"experiment": {"job": tiny, "injection": {"kind": "multisine"}}}),
    "tune" + T + "req-4" + T + "0" + T + c({"recording": F + "/fifo.json"}),
    "tune" + T + "req-5" + T + "0" + T + c({"recording": "/etc/hostname"}),
    "tune" + T + "req-6" + T + "0" + T + c({"recording": long_name}),
    "tune" + T + "req-7" + T + "0" + T + c({"recording": F + "/rec.json", "experiment": {"job": tiny}}),
    "tune" + T + "req-8" + T + "0" + T + c({"recording": F + "/rec.json", "options": {"min_z": "NaN", "held_out_fraction": 1e999}})]))
put("tuner_handlers", "approach-gain", "\n".join([
    "tune" + T + "ap-1" + T + "2" + T + c({"job": tiny}), "tune" + T + "ap-2" + T + "2" + T + c({"job": tiny, "injection": {}}),
    "tune" + T + "ap-3" + T + "2" + T + c({"job": with_(tiny, ["profile"], long_name)}),
    "tune" + T + "g-1" + T + "3" + T + c({"job": tiny}), "tune" + T + "g-2" + T + "3" + T + c({"job": tiny, "delta": 0.2, "setpoint": "smallest", "injection": {"duration_s": 2}}),
    "tune" + T + "g-3" + T + "3" + T + c({"job": tiny, "delta": "NaN"}), "tune" + T + "g-4" + T + "3" + T + c({"job": tiny, "delta": 1e999}),
    "tune" + T + "g-5" + T + "3" + T + c({"job": tiny, "setpoint": "max"}), "tune" + T + "g-6" + T + "3" + T + c({"job": tiny, "injection": {"amplitude_V": -1}}),
    "tune" + T + "r-1" + T + "4" + T + c({"job": tiny, "min_gain_margin_db": 6}), "tune" + T + "r-2" + T + "4" + T + c({"job": tiny, "min_gain_margin_db": -1e999}),
    "tune" + T + "r-3" + T + "4" + T + c({"job": tiny, "min_gain_margin_db": "6"}), "tune" + T + "r-4" + T + "3" + T + c({"job": tiny, "min_gain_margin_db": 6})]))
put("tuner_handlers", "frf", "\n".join([
    "tune" + T + "frf-1" + T + "1" + T + c({"job": tiny, "injection": {"kind": "noise", "amplitude_V": 0.02}}),
    "tune" + T + "frf-2" + T + "1" + T + c({"job": tiny, "injection": {"kind": "multisine", "lines": 1e9, "f_max_hz": "inf"}}),
    "tune" + T + "frf-3" + T + "1" + T + c({"job": with_(tiny, ["profile"], F + "/zero.json")}),
    "tune" + T + "../up" + T + "1" + T + c({"job": tiny}), "tune" + T + "frf-4" + T + "7" + T + c({"job": tiny}),
    "tune" + T + "frf-5" + T + "1" + T + deep_arr[:20000], "tune" + T + "frf-6" + T + "1" + T + "[]",
    "tune" + T + "air-1" + T + "5" + T + c({"job": tiny, "injection": {"kind": "band_noise", "amplitude_V": 0.2, "f_max_hz": 2000}}),
    "tune" + T + "air-2" + T + "5" + T + c({"job": tiny, "injection": {"kind": "band_noise", "f_max_hz": 1e999, "duration_s": "8"}}),
    "tune" + T + "creep-1" + T + "6" + T + c({"job": tiny, "options": {"drift_hold_s": 3, "max_record_s": 10}}),
    "tune" + T + "creep-2" + T + "6" + T + c({"job": tiny, "options": [1e999]}),
    "tune" + T + "creep-3" + T + "6" + T + c({"job": tiny, "injection": {"kind": "step", "amplitude_V": 11, "record_block": 0}}),
    "tune" + T + "air-3" + T + "5" + T + c({"job": tiny, "extra": 1}),
    "tune" + T + "ol-1" + T + "1" + T + c({"job": tiny, "open_loop": True, "open_loop_options": {"max_rounds": 2, "first_duration_s": 0.5}}),
    "tune" + T + "ol-2" + T + "1" + T + c({"job": tiny, "open_loop": "yes", "open_loop_options": {"max_rounds": 1e999}}),
    "tune" + T + "ol-3" + T + "1" + T + c({"job": tiny, "open_loop_options": {}}),
    "tune" + T + "ol-4" + T + "5" + T + c({"job": tiny, "open_loop": True}),
    "tune" + T + "ol-5" + T + "3" + T + c({"job": tiny, "frf": "open_loop", "open_loop_options": {"deflection_fraction": -1}}),
    "tune" + T + "ol-6" + T + "3" + T + c({"job": tiny, "frf": "sideways"}),
    "tune" + T + "ol-7" + T + "4" + T + c({"job": tiny, "open_loop_options": {"resolution_hz": "NaN"}})]))

# web (web_fuzz.cpp): HTTP requests as lines; @S@ / @C@ a live session's cookie and CSRF token.
H = "host: 127.0.0.1:8080\norigin: http://127.0.0.1:8080\n"
A = H + "cookie: afm_session=@S@\nx-csrf-token: @C@\n"
job = c(tiny)
for name, text in {
    "get-state": "GET\n/api/state\n" + H + "\n",
    "get-page": "GET\n/\n" + H + "\n",
    "asset-traversal": "GET\n/assets/../../etc/passwd\n" + H + "\n",
    "login": "POST\n/api/login\n" + H + "\n" + c({"user": "alice", "password": "correct horse"}),
    "login-bad": "POST\n/api/login\n" + H + "\n" + '{"user": [1], "password": {}}',
    "submit": "POST\n/api/jobs\n" + A + "\n" + '{"job": ' + job + ', "id": "ab"}',
    "submit-no-csrf": "POST\n/api/jobs\n" + H + "cookie: afm_session=@S@\n\n" + '{"job": ' + job + "}",
    "submit-deep": "POST\n/api/jobs\n" + A + "\n" + "[" * 5000 + "]" * 5000,
    "cancel": "DELETE\n/api/jobs/abc\n" + A + "\n",
    "cancel-post": "POST\n/api/jobs/abcd/cancel\n" + A + "\n{}",
    "lines": "!line 0 2 3 1e-9 2e-9 nan\n!line 1 2 3 1 2 3\nGET\n/api/jobs/j1/lines?from=1\n" + H + "\n",
    "lines-bad": "!line 5 2 3 1 2 3\n!line 0 99999999 3 1\nGET\n/api/jobs/j1/lines?from=-5\n" + H + "\n",
    "result": "GET\n/api/jobs/done/result\n" + H + "\n",
    "file": "GET\n/api/jobs/done/files/trace_height.png\n" + H + "\n",
    "file-bad": "GET\n/api/jobs/done/files/..%2f..\n" + H + "\n",
    "events": "GET\n/api/events\n" + H + "\nx\n\nevent: evil\r\ndata: y",
    "logout": "POST\n/api/logout\n" + A + "\n{}",
    "bad-host": "GET\n/api/state\nhost: evil.example\n\n",
}.items():
    put("web", name, text)
