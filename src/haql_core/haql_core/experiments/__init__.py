"""The grid-world experiments of Bianchi et al. (2008), Sec. 6.2, at full scale.

* :mod:`.worlds` -- the shipped 55 x 55 maps (package data ``maps/*.txt``, designed in :mod:`.map_design`);
* :mod:`.protocols` -- what happens in one session of 6.2.1 / 6.2.2 / 6.2.3 (world changes, heuristic build);
* :mod:`.runner` -- seeding, parallel resumable execution, one ``.npz`` per finished session;
* :mod:`.analysis` -- per-episode statistics and t-tests into tidy CSV;
* :mod:`.figures`, :mod:`.report` -- the paper's Figs 10-18 and ``report.md``;
* :mod:`.reproduce_cli` -- ``haql-grid reproduce {6.2.1,6.2.2,6.2.3,all}``.
"""
