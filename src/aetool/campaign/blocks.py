"""A long recording on a cluster: one crank-angle task, one task per time block, one finish.

The tasks read the store (never write it). The crank angle is decoded once by its own task
and handed to every block task (dask passes it worker to worker); each block task returns
its partial products (:class:`aetool.signal.blocks.BlockProducts`: bin sums, STFT sums,
clipping and non-finite runs, a few MB at most); the finish task merges them, reads the
pressure and returns what :func:`aetool.campaign.batch.process_task` returns for a
recording processed whole, so the writing client treats both alike. Each task records the
recording's generation as it read it: a recording ingested again between two of its tasks
is an error, not a mixed result.
"""

from __future__ import annotations

import uuid
from collections.abc import Sequence
from typing import Any

from aetool.campaign.batch import on_recording
from aetool.errors import StoreError


def crank_task(store_path: str, rec_id: str, config: Any) -> tuple[Any, int, list[str]]:
    """Decode a recording's crank angle (on a worker).

    Parameters
    ----------
    store_path : str
        The store, as an absolute path.
    rec_id : str
        The recording.
    config : PipelineConfig
        The pipeline settings.

    Returns
    -------
    tuple
        The :class:`aetool.signal.crank.CrankAngle`, the recording's generation as read and
        the warnings raised (one line each).
    """
    from aetool.signal.blocks import decode_crank

    return on_recording(store_path, rec_id, lambda rec: decode_crank(rec, config))


def block_task(
    store_path: str, rec_id: str, config: Any, crank: tuple[Any, int, list[str]], b0: int, b1: int
) -> tuple[Any, int, list[str]]:
    """Run the AE path over one time block of a recording (on a worker).

    Parameters
    ----------
    store_path : str
        The store, as an absolute path.
    rec_id : str
        The recording.
    config : PipelineConfig
        The pipeline settings.
    crank : tuple
        What :func:`crank_task` returned.
    b0 : int
        First AE sample of the block.
    b1 : int
        One past its last AE sample.

    Returns
    -------
    tuple
        The block's :class:`aetool.signal.blocks.BlockProducts`, the generation as read and
        the warnings raised.
    """
    from aetool.signal.blocks import process_block

    return on_recording(
        store_path, rec_id, lambda rec: process_block(rec, config, crank[0], b0, b1)
    )


def finish_task(
    store_path: str,
    rec_id: str,
    config: Any,
    crank: tuple[Any, int, list[str]],
    parts: Sequence[tuple[Any, int, list[str]]],
) -> tuple[Any, int, list[str], Any]:
    """Merge a recording's time blocks and finish its run (on a worker).

    Parameters
    ----------
    store_path : str
        The store, as an absolute path.
    rec_id : str
        The recording.
    config : PipelineConfig
        The pipeline settings.
    crank : tuple
        What :func:`crank_task` returned.
    parts : sequence of tuple
        What each :func:`block_task` returned.

    Returns
    -------
    tuple
        As :func:`aetool.campaign.batch.process_task`: the ProcessResult, the generation as
        read, the warnings raised (the crank's, the blocks', the finish's) and the product
        tree.

    Raises
    ------
    StoreError
        The recording was ingested again (or removed) while its tasks ran.
    """
    from aetool.signal.blocks import finish_blocks

    seen = {crank[1], *(p[1] for p in parts)}
    if len(seen) > 1:
        raise _reingested(store_path, rec_id)
    result, generation, caught = on_recording(
        store_path,
        rec_id,
        lambda rec: finish_blocks(rec, config, crank[0], [p[0] for p in parts]),
    )
    if seen != {generation}:  # ingested again after the blocks were read
        raise _reingested(store_path, rec_id)
    messages = [*crank[2], *(m for p in parts for m in p[2]), *caught]
    return result, generation, messages, result.to_tree()


def _reingested(store_path: str, rec_id: str) -> StoreError:
    return StoreError(
        f"{store_path}: recording {rec_id!r} was ingested again while its time blocks "
        "were processed; nothing written (run process again)"
    )


def submit_blocks(
    client: Any,
    store_path: str,
    rec_id: str,
    config: Any,
    blocks: Sequence[tuple[int, int]],
    retries: int,
    name: str,
) -> Any:
    """Submit one recording's crank, block and finish tasks; the finish task's future.

    Parameters
    ----------
    client : distributed.Client
        Where the tasks run.
    store_path : str
        The store, as an absolute path.
    rec_id : str
        The recording.
    config : PipelineConfig
        The pipeline settings.
    blocks : sequence of (int, int)
        The time blocks (:func:`aetool.signal.blocks.plan_blocks`).
    retries : int
        Times the scheduler retries a task that raised.
    name : str
        Prefix of the tasks' keys.

    Returns
    -------
    distributed.Future
        The finish task's future (its result is :func:`finish_task`'s).
    """
    token = uuid.uuid4().hex[:8]
    opts = {"retries": retries, "pure": False}
    crank = client.submit(
        crank_task, store_path, rec_id, config, key=f"{name}-crank-{token}", **opts
    )
    parts = [
        client.submit(
            block_task,
            store_path,
            rec_id,
            config,
            crank,
            b0,
            b1,
            key=f"{name}-block{k}-{token}",
            **opts,
        )
        for k, (b0, b1) in enumerate(blocks)
    ]
    return client.submit(
        finish_task, store_path, rec_id, config, crank, parts, key=f"{name}-finish-{token}", **opts
    )


def run_blocks_here(
    store_path: str, rec_id: str, config: Any, blocks: Sequence[tuple[int, int]]
) -> tuple[Any, int, list[str], Any]:
    """The tasks of :func:`submit_blocks`, one after the other in this process.

    Parameters
    ----------
    store_path : str
        The store.
    rec_id : str
        The recording.
    config : PipelineConfig
        The pipeline settings.
    blocks : sequence of (int, int)
        The time blocks.

    Returns
    -------
    tuple
        What :func:`finish_task` returns.
    """
    crank = crank_task(store_path, rec_id, config)
    parts = [block_task(store_path, rec_id, config, crank, b0, b1) for b0, b1 in blocks]
    return finish_task(store_path, rec_id, config, crank, parts)
