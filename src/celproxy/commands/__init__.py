"""The commands: one module per ``celproxy`` command, each its whole step from paths to files.

A command reads its inputs (:mod:`celproxy.io`), runs the method on arrays (:mod:`celproxy.pipeline`
and below), writes its output folder as a whole (:func:`celproxy.io.outdir.output_folder`) and returns
a typed result. :mod:`celproxy.cli` only parses arguments into these calls, prints their results and
maps errors to exit codes; ``celproxy demo`` and the web app call the same functions.

==================  =====================================  ===========================================
command             module                                 entry point
==================  =====================================  ===========================================
``import``          :mod:`.importing`                      :func:`~.importing.run_import`
``synth``           :mod:`.synth`                          :func:`~.synth.run_synth`
``align``           :mod:`.align`                          :func:`~.align.align_command` (:func:`~.align.run_align`)
``find-prior``      :mod:`.find_prior`                     :func:`~.find_prior.run_find_prior`
``solve``           :mod:`.solve`                          :func:`~.solve.run_solve`
``simulate``        :mod:`.simulate`                       :func:`~.simulate.run_simulate`
``composite``       :mod:`.composite`                      :func:`~.composite.run_composite`
``preview``         :mod:`.preview`                        :func:`~.preview.run_preview`
``batch``           :mod:`.batch`                          :func:`~.batch.run_batch` (per shot :func:`~.batch.run_shot`)
``demo``            :mod:`.demo`                           :func:`~.demo.run_demo`
==================  =====================================  ===========================================

``info`` is :func:`celproxy.io.describe.describe_file`; ``evaluate`` is :mod:`celproxy.evaluate`;
``annotate`` is :mod:`celproxy.annotate`. Option values that are more than a number are parsed in
:mod:`.options`.
"""

__all__ = ["importing", "synth", "align", "find_prior", "solve", "simulate", "composite", "preview", "batch", "demo", "options"]
