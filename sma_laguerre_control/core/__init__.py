"""
The controller itself, ROS-free (numpy only): what the paper's equations say.

``laguerre``
    The Laguerre network (eqs. 4-10) and its state filter.
``identification``
    DF-RLS (eqs. 11-14), exponential-forgetting RLS, the outlier bound.
``control``
    The predictive law (eqs. 15-21), saturated and guarded; the PI baseline.
``model_input``
    Whether the model input is the voltage or the signed squared voltage.
``model_rate``
    The model's own period: which samples are model ticks, missed periods, clock jumps.
``sample_guard``
    Bad samples (non-finite, out of range, jumps, stuck) held before they reach the model.
``lockstep``
    Lockstep runs over messages: a sample paired with its weights and stamped reference
    (``LockstepSync``), and the controller's statistics (``LawStatistics``).
``loop``
    The settings and profiles (``LoopSettings``, ``PROFILES``), the order of operations on
    one sample (``SampleFront``, ``act``) and the offline closed loop (``ClosedLoop``); the
    nodes run the same objects.
``batch``
    K joints at once, as arrays: the model states, the identifiers, the laws and the sample
    front of a hand, each joint to the bit what the one-joint objects above compute.
``joints``
    The batched objects from K ``LoopSettings`` (``HAND_WIDE``: the settings of the whole
    hand) and the hand's offline loop (``JointsLoop``).

Nothing here imports anything outside ``core`` (test_architecture checks it).
"""
