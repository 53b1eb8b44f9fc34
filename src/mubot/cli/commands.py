"""Registry of the CLI sub-commands: name → (add arguments, run). Imports stay lazy so that
``mubot --help`` does not load the simulator."""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable

HELP = {
    "robots": "list the robot presets with their key dimensions",
    "simulate": "simulate a robot under a sine wave, a voltage file or a CPG; print summary metrics",
    "cpg": "integrate a Matsuoka CPG alone; print frequency, amplitudes and phase lags",
    "train": "learn CPG parameters (PGPE, CMA-ES, Bayesian optimisation, random search); write a run directory",
    "report": "figures and a self-contained HTML report of a training run",
    "animate": "animate the robot swimming (GIF, or MP4 with ffmpeg); --tank: a synthetic top-view tank video to check mubot track",
    "calibrate": "fit a robot's physical parameters (drag, friction, joint damping, ...) to measured gaits",
    "sweep": "many trainings over axes of settings and seeds, on a process pool or Ray; summary.csv and report.html",
    "tune": "search training settings with Optuna (TPE, pruning); write the best as a training TOML",
    "learn": "create a run whose rewards are measured outside (the robot): then mubot ask and mubot tell",
    "ask": "the next parameter set of an external-reward run, as a CPG TOML, C module and voltage table",
    "tell": "the measured reward of an asked parameter set; the optimiser steps when a batch is whole",
    "track": "measure the robot in a top-view video of the tank (OpenCV): speed, heading, tail beat; tell a run, add a measurement",
    "export": "write a learned CPG as dependency-free C99 (mubot_cpg.h, mubot_cpg.c, a trace driver) for the robot's controller",
    "verify": "re-simulate a run's answer or a CPG file at dt/2, dt/4 and from perturbed starts; flag dt_sensitive, start_sensitive",
}


def _lazy(module: str) -> tuple[Callable[[argparse.ArgumentParser], None], Callable[[argparse.Namespace], int]]:
    def register(p: argparse.ArgumentParser) -> None:
        importlib.import_module(f"mubot.cli.{module}").register(p)

    def run(args: argparse.Namespace) -> int:
        return importlib.import_module(f"mubot.cli.{module}").run(args)

    return register, run


COMMANDS = {
    "robots": _lazy("robots_cmd"),
    "simulate": _lazy("simulate_cmd"),
    "cpg": _lazy("cpg_cmd"),
    "train": _lazy("train_cmd"),
    "report": _lazy("report_cmd"),
    "animate": _lazy("animate_cmd"),
    "calibrate": _lazy("calibrate_cmd"),
    "sweep": _lazy("sweep_cmd"),
    "tune": _lazy("tune_cmd"),
    "export": _lazy("export_cmd"),
    "learn": _lazy("learn_cmd"),
    "ask": _lazy("ask_cmd"),
    "tell": _lazy("tell_cmd"),
    "verify": _lazy("verify_cmd"),
    "track": _lazy("track_cmd"),
}
