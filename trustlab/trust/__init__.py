"""Trust models compared on the same episodes (`trustlab trust compare`): the scenarios, the live
runs on the core (locally or on Ray), the offline track over the studies' recordings, the
metrics, summary, report and figures. The models themselves are ``domain.trust``'s."""

#: the compare's default scenarios (files of trustlab/trust/scenarios/), in report order
DEFAULT_SCENARIOS = ("study", "swap", "adversarial", "drift")
