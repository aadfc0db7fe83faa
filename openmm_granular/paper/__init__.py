"""The paper: every protocol of Upadhyaya, Gómez and Vitelli, its claims and the report.

Rooms: ``registry`` (THE list of protocols: name, figure, parameter file, outputs and the
claims each tests), ``protocol`` (what every protocol shares: parameters, the command
line, summaries), one module per protocol family (``figure2``: Fig. 2a, its inset, 2b,
2c; ``figure3``: the fluctuating state and Fig. 3a-c; ``chain_1d``: the appendix's 1D
checks; ``orientation``; ``snapshots``), ``study`` (decay studies over seeds), ``larger``
(the larger-size studies of what the paper leaves open, read from their outputs), ``figures``
(the panels), ``claims`` (each claim against its measurement), ``report`` (``report.md``
and ``report.html``) and ``reproduce`` (everything, end to end).  The parameter files are
package data in ``config/``, so an installed package runs every protocol::

    openmm-granular run fig2a --quick --out runs/fig2a
    python -m openmm_granular.paper fig2a --quick

Reduced units throughout: σ, m, K, τ.
"""
