"""The reference node's stepping, free of ROS: which samples go out when, and when the
node ends.

Sample k is the reference at t_k = k Td, the (k+1)-th sample published on every topic.
:class:`ReferenceStepper` publishes samples in order up to a step it is given, never past
the run's last step K - 1 (a bag then holds as many samples of each reference topic as
y): lockstep up to ``lead`` samples ahead of the step of the plant's ``/clock``
(:meth:`~ReferenceStepper.on_clock`), realtime up to ``RT_LEAD`` ahead of the newest
y (:meth:`~ReferenceStepper.on_y`, then :meth:`~ReferenceStepper.after_take` once per
batch of y).
"""
from __future__ import annotations

#: lockstep: samples ahead of /clock beyond 2 clock_every
LEAD = 2
#: realtime: samples ahead of /y (0.2 s at 2 ms): a late reference never holds up the loop
RT_LEAD = 100


class ReferenceStepper:
    """``ref``: the generator (``output()``: the values of sample k on every topic,
    ``step()``: on to sample k + 1); ``publish(values)``: send one sample on every topic;
    ``K``: the run length (None: until stopped); ``td``: the sample time [s];
    ``clock_every``: the plant's /clock period in steps (lockstep); ``finish(text)``:
    end the node once the plant has reached the run's last step (it does not return)."""

    def __init__(self, ref, publish, K: int | None, td: float, clock_every: int, finish):
        self.ref = ref
        self.publish = publish
        self.K = K
        self.td = td
        self.lead = 2 * clock_every + LEAD     # lockstep: ahead of /clock, which comes every clock_every steps
        self.finish = finish
        self.published = 0        # samples published so far (= index of the next one)
        self.k_newest = -1        # realtime: index of the newest y seen

    def publish_up_to(self, k: int) -> None:
        """Publish samples up to k, never past the run's last step (K - 1)."""
        if self.K is not None:
            k = min(k, self.K - 1)
        ref, publish = self.ref, self.publish
        while self.published <= k:
            publish(ref.output())
            ref.step()
            self.published += 1

    def check_done(self, k: int) -> None:
        """With a run length, end once the plant has reached its last step (K - 1)."""
        if self.K is not None and k >= self.K - 1:
            self.finish(f"reference_node: done, the run's last step ({k}) reached; "
                        f"{self.published} samples published")

    def step_of_clock(self, sec: int, nanosec: int) -> int:
        """The step of a /clock time."""
        return round((sec * 1_000_000_000 + nanosec) / (self.td * 1e9))

    def on_clock(self, sec: int, nanosec: int) -> None:
        """lockstep: the plant's /clock of step k: the samples up to k + lead."""
        k = self.step_of_clock(sec, nanosec)
        self.publish_up_to(k + self.lead)
        self.check_done(k)

    def on_y(self, k: int) -> None:
        """realtime: y_k arrived (k: its publication sequence number minus one)."""
        if k > self.k_newest:
            self.k_newest = k

    def after_take(self) -> None:
        """realtime: keep the reference RT_LEAD samples ahead of the newest y (also before
        the controller listens: a plant already running is caught up with at once, and a
        controller that joins later finds the samples ahead of the y it gets)."""
        if self.k_newest >= 0:
            self.publish_up_to(self.k_newest + RT_LEAD)
            self.check_done(self.k_newest)
