"""Executed notebooks without timings (:mod:`avlib.notebook_tidy`): the same inputs give the same bytes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from avlib.notebook_tidy import main


def _executed(start: str, cell_id: str) -> dict:
    timing = {"start_time": start, "end_time": start, "duration": 0.5}
    table = {"output_type": "execute_result", "execution_count": 3, "metadata": {},
             "data": {"text/html": ["<table>", "</table>"], "text/plain": ["   pearson_r\n0  0.5"]}}
    return {"nbformat": 4, "nbformat_minor": 5,
            "metadata": {"papermill": {**timing, "parameters": {"out_dir": "data/analysis"}}, "kernelspec": {}},
            "cells": [{"cell_type": "code", "id": cell_id, "execution_count": 1, "source": "x = 1",
                       "metadata": {"tags": ["injected-parameters"], "papermill": dict(timing, status="completed"),
                                    "execution": {"iopub.status.busy": start}}, "outputs": []},
                      {"cell_type": "code", "id": "c2", "execution_count": 2, "source": "print('3 runs')",
                       "metadata": {"papermill": timing}, "outputs": [
                           {"output_type": "stream", "name": "stdout", "text": ["3 runs\n"]}, table]}]}


def test_two_runs_that_differ_only_in_timings_write_the_same_bytes(tmp_path: Path,
                                                                     capsys: pytest.CaptureFixture[str]) -> None:
    first, second = tmp_path / "a.ipynb", tmp_path / "b.ipynb"
    first.write_text(json.dumps(_executed("2026-12-18T05:46:33", "5025cab1")))
    second.write_text(json.dumps(_executed("2026-12-19T07:00:01", "4eec94ff")))
    assert main([str(first), str(second)]) == 0
    assert first.read_bytes() == second.read_bytes()
    nb = json.loads(first.read_text())
    assert nb["metadata"]["papermill"] == {"parameters": {"out_dir": "data/analysis"}}  # what ran, not when
    assert nb["cells"][0]["metadata"] == {"tags": ["injected-parameters"], "papermill": {"status": "completed"}}
    out = capsys.readouterr().out
    assert "  | 3 runs\n" in out and "ran 2 code cells; shows 1 tables and 0 figures" in out and "pearson_r" not in out
