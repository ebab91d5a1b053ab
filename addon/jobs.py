"""Engine work in a worker thread, polled by a modal operator: the one helper every long
operator shares (Trace, Tensor Surfaces).

:class:`BackgroundJob` runs ``work(progress, cancel)`` in a daemon thread; the engine's kernels
release the GIL, so Blender's UI stays responsive. ``fraction`` and ``message`` follow the
engine's progress callback, :meth:`BackgroundJob.cancel` makes its cancel check return True (it
then raises ``Cancelled``, kept in ``error``). Blender data is only touched by the caller, in
the main thread, once ``done``.

:class:`ModalJobOperator` is the operator side: ``invoke`` runs ``execute`` in background mode
(no event loop there) and otherwise starts the job with a timer, shows the progress in the
status bar, lets Esc cancel, and calls ``finish_job(context, result)`` in the main thread.
"""

import threading


class BackgroundJob:
    """``work(progress, cancel)`` run in a worker thread (see the module docstring)."""

    def __init__(self, work, label="Working", name="metric-pseudomesh-job"):
        self.work = work
        self.label = label
        self.fraction = 0.0
        self.message = "starting"
        self.result = None
        self.error = None
        self.done = False
        self._cancel = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)

    def start(self):
        self._thread.start()
        return self

    def _progress(self, fraction, message):
        self.fraction, self.message = float(fraction), str(message)

    def _run(self):
        try:
            self.result = self.work(self._progress, lambda: self._cancel)
        except BaseException as exc:  # re-raised by the caller in the main thread
            self.error = exc
        finally:
            self.done = True

    def cancel(self):
        self._cancel = True

    def wait(self, timeout=None):
        """Join the worker (up to ``timeout`` seconds); returns ``done``."""
        if self._thread.is_alive() or self._thread.ident is not None:
            self._thread.join(timeout)
        return self.done

    def status_text(self):
        return f"{self.label}: {100 * self.fraction:.0f}% ({self.message}) — Esc to cancel"


class ModalJobOperator:
    """Mixin for an operator whose ``start_job(context)`` returns a started :class:`BackgroundJob`
    and whose ``finish_job(context, job)`` writes the result into the scene (main thread)."""

    _timer = None
    _job = None

    def invoke(self, context, event):
        import bpy

        if bpy.app.background or context.window is None:
            return self.execute(context)
        return self._start_modal(context)

    def _start_modal(self, context):
        job = self.start_job(context)
        if not isinstance(job, BackgroundJob):  # start_job reported an error
            return job
        self._job = job
        wm = context.window_manager
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.progress_begin(0, 1000)
        wm.modal_handler_add(self)
        return {"RUNNING_MODAL"}

    def _cleanup(self, context):
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        if context.workspace is not None:
            context.workspace.status_text_set(None)

    def modal(self, context, event):
        job = self._job
        if event.type == "ESC" and event.value == "PRESS":
            job.cancel()
        if event.type != "TIMER":
            return {"PASS_THROUGH"}
        if not job.done:
            context.window_manager.progress_update(int(1000 * job.fraction))
            if context.workspace is not None:
                context.workspace.status_text_set(job.status_text())
            return {"PASS_THROUGH"}
        job.wait()
        self._cleanup(context)
        return self.finish_job(context, job)

    def cancel(self, context):
        if self._job is not None:
            self._job.cancel()
            self._job.wait()
        self._cleanup(context)
