"""How a request's config hash becomes an experiment, an evaluator and an executor.

A mixin of :class:`~.node.Worker`: configs are fetched once per hash from
``sgoce/<run>/config/<hash>`` (the hash checked) and cached with their evaluators; the
executor depends on the evaluator's kind and the ``pool`` mode. It uses the worker's
``wid``, ``slots``, ``pool_mode``, ``config_timeout_s``, ``configs``, ``evaluators``,
``executors``, ``make_evaluator``, ``rejections`` and ``_session``.
"""

from __future__ import annotations

import logging
import multiprocessing
from concurrent.futures import Executor, ProcessPoolExecutor, ThreadPoolExecutor
from typing import Any

from .. import protocol as P
from .evaluators import CPU_KINDS

log = logging.getLogger("sgoce.worker")


class Configs:
    def _evaluator_for(self, run: str, h: str) -> tuple[dict, Any] | str:
        """The experiment and evaluator of config ``h`` (fetched and built once), or why
        there is none (the nack's reason)."""
        exp = self.configs.get(h)
        if exp is None:
            exp = self._fetch_config(run, h)
            if exp is None:
                return f"config {h[:12]} unavailable"
            self.configs[h] = exp
        ev = self.evaluators.get(h)
        if ev is None:
            try:
                ev = self.evaluators[h] = self.make_evaluator(exp)
            except Exception as e:
                return f"cannot build evaluator: {e}"[:500]
        return exp, ev

    def _fetch_config(self, run: str, h: str) -> dict | None:
        key = P.key_config(run, h)
        try:
            replies = self._session.get(key, timeout=self.config_timeout_s)
            for reply in replies:
                if reply.ok is None:
                    continue
                msg = P.decode(reply.ok.payload.to_bytes(), "config")
                if not msg:
                    self.rejections.add(msg, key)
                    continue
                if msg["hash"] != h:
                    self.rejections.add(P.Rejection("hash_mismatch",
                                                    f"asked {h}, got {msg['hash']}"))
                    continue
                return msg["experiment"]
        except Exception as e:
            log.warning("worker %s: config %s fetch failed: %s", self.wid, h[:12], e)
        return None

    def _executor_for(self, h: str, experiment: dict) -> Executor | None:
        """None = evaluate inline in the main loop (instant evaluators)."""
        ekind = (experiment.get("evaluator") or {}).get("kind", "sim")
        mode = self.pool_mode
        if mode == "auto":
            if ekind == "null":
                return None
            mode = "process" if (ekind in CPU_KINDS and self.slots > 1) else "thread"
        if mode == "inline":
            return None
        key = f"{mode}"
        ex = self.executors.get(key)
        if ex is None:
            if mode == "process":
                ex = ProcessPoolExecutor(self.slots,
                                         mp_context=multiprocessing.get_context("spawn"))
            else:
                ex = ThreadPoolExecutor(self.slots, thread_name_prefix="eval")
            self.executors[key] = ex
        return ex
