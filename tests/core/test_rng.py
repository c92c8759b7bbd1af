def test_child_seed_is_the_spawned_child_of_every_runner():
    """One derivation serves grid, experiments and robot: child_seed(root, k) == SeedSequence(root).spawn(n)[k]."""
    import numpy as np

    from haql_core.rng import child_seed
    from haql_core.session import session_seeds

    spawned = np.random.SeedSequence(11).spawn(5)
    for k in range(5):
        assert (child_seed(11, k).generate_state(4) == spawned[k].generate_state(4)).all()
        assert (session_seeds(11, 5)[k].generate_state(4) == spawned[k].generate_state(4)).all()
    nested = np.random.SeedSequence(3).spawn(2)[1].spawn(3)[2].spawn(4)[0]
    assert (child_seed(3, 1, 2, 0).generate_state(4) == nested.generate_state(4)).all()
