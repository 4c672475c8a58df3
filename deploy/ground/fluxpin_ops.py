#!/usr/bin/env python3
"""Operations procedures against a running Fluxpin pair, through Yamcs (yamcs-client).

This module owns the procedure harness the files of `deploy/ground/procedures/` are
written with, in the style of F Prime's GDS integration-test API: each step sends
commands through Yamcs and waits on their command-history stages, or asserts telemetry
predicates with deadlines; every step is printed as it ends (PASS or FAIL, its time,
what it saw), and the first failed step ends the procedure with exit status 1 and the
step named.

    from fluxpin_ops import Procedure
    def run(p):
        p.step("ping is executed", lambda: p.send_and_await_completion("ping"))
    Procedure.main(__doc__, run)

Command line of every procedure: `--yamcs HOST:PORT` (default 127.0.0.1 and
FLUXPIN_YAMCS_HTTP_PORT or 8090: the Yamcs `sil ground up` starts), `--instance NAME`
(default `fluxpin`), and `--set NAME=VALUE` (repeatable) for the parameters a procedure
declares with their defaults (`Procedure.main(__doc__, run, {"hold_s": 60.0})`, read in
`run` as `p.param("hold_s")`; `--help` lists them). `sil ground procedure NAME` runs one
with the Yamcs venv's python.

Telemetry is read from one realtime parameter subscription opened at start (every
sample, with Yamcs's alarm evaluation); commands go through one command connection, so
each command's stages (Verifier_Received, Verifier_Accepted, Verifier_Complete,
CommandComplete) are seen as Yamcs records them.
"""
import argparse
import math
import os
import sys
import threading
import time

SPACE = "/fluxpin/"

try:  # yamcs-client raises its own TimeoutError, not the builtin one
    from yamcs.client.core.exceptions import TimeoutError as YamcsTimeout

    TIMEOUTS = (TimeoutError, YamcsTimeout)
except ImportError:  # the harness still imports, so --help works without the venv
    TIMEOUTS = (TimeoutError,)


class StepFailed(Exception):
    """A step's expectation did not hold; the text says what was seen."""


class Procedure:
    def __init__(self, url, instance, title, params=None):
        from yamcs.client import YamcsClient

        self.title = title
        self.client = YamcsClient(url)
        self.instance = instance
        self.proc = self.client.get_processor(instance, "realtime")
        self.commands = self.proc.create_command_connection()
        self.lock = threading.Lock()
        self.cond = threading.Condition(self.lock)
        # name -> list of (receive monotonic s, eng value, monitoring result)
        self.samples = {}
        self.latest = {}
        # One dict per delivery (the parameters of one packet arrive together).
        self.rows = []
        self.step_no = 0
        self.t0 = time.monotonic()
        self.names = []
        self.params = dict(params or {})

    # --- telemetry -------------------------------------------------------------------

    def watch(self, names):
        """Subscribes to the /fluxpin/ parameters `names` (every sample from now on)."""
        new = [n for n in names if n not in self.names]
        if not new:
            return
        self.names += new
        self.proc.create_parameter_subscription(
            [SPACE + n for n in new], on_data=self._on_data, send_from_cache=True
        )

    def _on_data(self, data):
        now = time.monotonic()
        with self.cond:
            self.rows.append({pv.name.rsplit("/", 1)[-1]: pv.eng_value for pv in data.parameters})
            for pv in data.parameters:
                n = pv.name.rsplit("/", 1)[-1]
                mr = str(pv.monitoring_result) if pv.monitoring_result else "IN_LIMITS"
                s = (now, pv.eng_value, mr)
                self.samples.setdefault(n, []).append(s)
                self.latest[n] = s
            self.cond.notify_all()

    def value(self, name, within_s=10.0):
        """The newest value of `name`, waiting up to `within_s` for a first one."""
        self.watch([name])
        deadline = time.monotonic() + within_s
        with self.cond:
            while name not in self.latest:
                left = deadline - time.monotonic()
                if left <= 0:
                    raise StepFailed(f"no {name} sample within {within_s:g} s (is the pair running?)")
                self.cond.wait(left)
            return self.latest[name][1]

    def fsw_time_s(self):
        """The fsw's run time of its newest fsw_state, in s: the clock exec_time_s is
        measured on (`t_run_s`; `t_ns` is CLOCK_MONOTONIC in real time)."""
        return self.value("t_run_s")

    def packets_with(self, *names):
        """The deliveries so far that carry every one of `names` (one packet each), as dicts."""
        with self.cond:
            return [r for r in self.rows if all(n in r for n in names)]

    def await_parameter(self, name, pred, within_s, what=""):
        """Waits until a new sample of `name` satisfies `pred`; returns that value."""
        self.watch([name])
        start = time.monotonic()
        deadline = start + within_s
        last = None
        with self.cond:
            seen = len(self.samples.get(name, []))
            while True:
                got = self.samples.get(name, [])
                for (_, v, _) in got[seen:]:
                    last = v
                    if pred(v):
                        return v
                seen = len(got)
                left = deadline - time.monotonic()
                if left <= 0:
                    raise StepFailed(
                        f"{name} never {what or 'matched'} within {within_s:g} s (last {fmt(last)})"
                    )
                self.cond.wait(left)

    def hold_parameter(self, name, pred, for_s, what=""):
        """Every sample of `name` for `for_s` satisfies `pred` (and some arrive)."""
        self.watch([name])
        with self.cond:
            seen = len(self.samples.get(name, []))
        time.sleep(for_s)
        with self.cond:
            got = self.samples.get(name, [])[seen:]
        if not got:
            raise StepFailed(f"no {name} sample in {for_s:g} s")
        bad = [v for (_, v, _) in got if not pred(v)]
        if bad:
            raise StepFailed(
                f"{len(bad)} of {len(got)} {name} samples not {what or 'as expected'} (first {fmt(bad[0])})"
            )
        vals = [v for (_, v, _) in got if isinstance(v, float) and math.isfinite(v)]
        span = f", {min(vals):.7g} .. {max(vals):.7g}" if vals else ""
        return f"{len(got)} samples{span}"

    def await_alarm(self, name, levels, within_s):
        """Waits until Yamcs reports `name` at one of `levels` (e.g. {"CRITICAL"})."""
        return self._await_monitoring(name, lambda m: m in levels, within_s, f"in {sorted(levels)}")

    def await_in_limits(self, name, within_s):
        """Waits until Yamcs reports `name` back in limits (its alarm cleared)."""
        return self._await_monitoring(name, lambda m: m == "IN_LIMITS", within_s, "in limits")

    def _await_monitoring(self, name, pred, within_s, what):
        self.watch([name])
        deadline = time.monotonic() + within_s
        last = None
        with self.cond:
            seen = 0
            while True:
                got = self.samples.get(name, [])
                for (_, v, m) in got[seen:]:
                    last = (v, m)
                    if pred(m):
                        return f"{name} = {fmt(v)}: {m}"
                seen = len(got)
                left = deadline - time.monotonic()
                if left <= 0:
                    raise StepFailed(f"{name} not {what} within {within_s:g} s (last {last})")
                self.cond.wait(left)

    # --- commands --------------------------------------------------------------------

    def send(self, name, args=None):
        """Issues /fluxpin/NAME with `args`; Yamcs's own refusal is a failed step."""
        try:
            return self.commands.issue(SPACE + name, args=args or None)
        except Exception as e:  # argument out of the MDB's range, unknown command
            raise StepFailed(f"Yamcs refused {name}: {e}")

    def _await_complete(self, c, name, within_s):
        try:
            c.await_complete(timeout=within_s)
        except TIMEOUTS:
            raise StepFailed(f"{name} not complete within {within_s:g} s ({stages(c)})")

    def send_and_await_completion(self, name, args=None, within_s=10.0):
        """Sends a command and waits until Yamcs records it completed, successfully."""
        c = self.send(name, args)
        self.await_completion(c, name, within_s)
        return c

    def send_and_await_acceptance(self, name, args=None, within_s=10.0):
        """Sends a command and waits for its Accepted stage (a time-tagged one: queued)."""
        c = self.send(name, args)
        ack = await_stage(c, "Verifier_Accepted", within_s, name)
        if ack.status != "OK":
            raise StepFailed(f"{name} not accepted: {ack.status} {ack.message or ''} ({stages(c)})")
        return c

    def await_completion(self, c, name, within_s):
        """Waits for an already sent command to complete successfully."""
        self._await_complete(c, name, within_s)
        if not c.is_success():
            raise StepFailed(f"{name} failed: {c.error} ({stages(c)})")
        return stages(c)

    def send_and_await_failure(self, name, args=None, within_s=10.0, reason=""):
        """Sends a command that the fsw must refuse; its history must carry `reason`."""
        c = self.send(name, args)
        self._await_complete(c, name, within_s)
        if c.is_success():
            raise StepFailed(f"{name} completed, expected a refusal ({stages(c)})")
        err = c.error or ""
        if reason not in err:
            raise StepFailed(f"{name} failed with {err!r}, expected one naming {reason!r}")
        return c

    # --- the report ------------------------------------------------------------------

    def step(self, title, fn):
        """Runs one step; prints PASS with its result, or FAIL and ends the procedure."""
        self.step_no += 1
        t = time.monotonic()
        try:
            got = fn()
        except StepFailed as e:
            print(f"FAIL step {self.step_no}: {title}: {e} ({time.monotonic() - t:.1f} s)", flush=True)
            print(f"procedure {self.title}: FAILED at step {self.step_no} ({title})", flush=True)
            os._exit(1)
        except Exception as e:  # a broken link to Yamcs is a failed step too
            print(f"FAIL step {self.step_no}: {title}: {type(e).__name__}: {e}", flush=True)
            print(f"procedure {self.title}: FAILED at step {self.step_no} ({title})", flush=True)
            os._exit(1)
        detail = got if isinstance(got, str) else (stages(got) if hasattr(got, "acknowledgments") else fmt(got))
        print(f"PASS step {self.step_no}: {title} ({time.monotonic() - t:.1f} s): {detail}", flush=True)
        return got

    def param(self, name):
        """A declared parameter: its default, or the value `--set NAME=VALUE` gave."""
        return self.params[name]

    @staticmethod
    def main(doc, run, params=None):
        """Parses the command line, runs `run(p)`, prints the verdict and exits.

        `params`: the procedure's parameters and their defaults (numbers), which
        `--set NAME=VALUE` overrides; an unknown name or a value that is not a number
        exits 2 naming it."""
        params = dict(params or {})
        title = os.path.splitext(os.path.basename(sys.argv[0]))[0]
        port = os.environ.get("FLUXPIN_YAMCS_HTTP_PORT", "8090")
        listed = ", ".join(f"{k}={v:g}" for k, v in params.items()) or "none"
        ap = argparse.ArgumentParser(prog=title, description=doc)
        ap.add_argument("--yamcs", default=f"127.0.0.1:{port}", help="Yamcs HOST:PORT")
        ap.add_argument("--instance", default="fluxpin", help="Yamcs instance")
        ap.add_argument(
            "--set",
            action="append",
            default=[],
            metavar="NAME=VALUE",
            help=f"a parameter of this procedure (defaults: {listed})",
        )
        a = ap.parse_args()
        for item in a.set:
            name, eq, value = item.partition("=")
            if not eq or name not in params:
                ap.error(f"--set {item}: no parameter {name!r} (this procedure has: {listed})")
            try:
                params[name] = float(value)
            except ValueError:
                ap.error(f"--set {item}: {value!r} is not a number")
        url = a.yamcs.split("://", 1)[-1].rstrip("/")
        shown = "".join(f" {k}={v:g}" for k, v in params.items())
        print(f"procedure {title} against {url} instance {a.instance}{shown}", flush=True)
        try:
            p = Procedure(url, a.instance, title, params)
        except Exception as e:
            print(f"FAIL step 0: connect to Yamcs at {url}: {e}", flush=True)
            os._exit(1)
        run(p)
        print(f"procedure {title}: PASSED, {p.step_no} steps in {time.monotonic() - p.t0:.1f} s", flush=True)
        # A subscription's cancel blocks for seconds: the process ends without it.
        os._exit(0)


def await_stage(c, stage, within_s, name):
    try:
        return c.await_acknowledgment(stage, timeout=within_s)
    except TIMEOUTS:
        raise StepFailed(f"{name}: no {stage} within {within_s:g} s ({stages(c)})")


def stages(c):
    """A command's stages as Yamcs recorded them, e.g. `Verifier_Received OK, ...`."""
    acks = c.acknowledgments
    order = ["Acknowledge_Queued", "Acknowledge_Released", "Acknowledge_Sent",
             "Verifier_Received", "Verifier_Accepted", "Verifier_Complete", "Verifier_Failed"]
    parts = [f"{k.replace('Acknowledge_', '').replace('Verifier_', '')} {acks[k].status}"
             for k in order if k in acks]
    done = c.attributes.get("CommandComplete_Status")
    if done:
        parts.append(f"complete {done}")
    return ", ".join(parts)


def fmt(v):
    if isinstance(v, float):
        return f"{v:.7g}"
    return str(v)
