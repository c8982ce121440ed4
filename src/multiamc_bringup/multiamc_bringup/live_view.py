"""The live view: the graph's topics served over the Foxglove WebSocket protocol while a run goes.

A ``foxglove-sdk`` WebSocket server with one channel per topic of the graph
(its absolute name, the ros2msg schema of its type, CDR encoding). The
recorder hands every sample it stores to :meth:`LiveView.log` as the CDR
bytes it received, stamped with its step's sim time k·Ts, as in the bag; so
one Foxglove layout serves the live view and a recorded bag alike.

The server runs in the SDK's own threads and keeps a bounded backlog per
viewer (the oldest samples are dropped when it is full; a viewer that
cannot keep up is disconnected): a slow or vanished viewer loses its own
samples, and ``log`` never waits for it. The view sits beside the recorder,
outside the loop, so it cannot delay a step either.

Besides the graph's topics it carries ``NS/theta_star`` (the scenario's true
θ*, which the recorder writes beside each θσ, into the bag as well), so that
θσ can be drawn against θ*.
"""
from __future__ import annotations

from multiamc_bag.message_types import TYPESTORE
from multiamc_bag.writer import THETA_STAR_TOPIC, TOPIC_TYPES, full_topic, sample_time_ns

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765


def layout(namespace: str, candidates: int, estimators: int, parameters: int) -> str:
    """The Foxglove layout (JSON, foxglove-sdk's layout format) of the paper's plots for a graph.

    y with y_m; u; each θσ component with θ*; β (``candidates`` weights); σ and J_1..J_M
    (``estimators``) from the diagnostics. Every series is plotted against the sample's log time, k·Ts
    live and in the bag alike.
    """
    import foxglove.layouts as fl

    def plot(title: str, series: list[tuple[str, str, str]]):
        paths = [fl.PlotSeries(value=f"{full_topic(namespace, topic)}.{field}", label=label,
                               timestamp_method="receiveTime") for topic, field, label in series]
        return fl.SplitItem(content=fl.PlotPanel(title=title, config=fl.PlotConfig(paths=paths, is_synced=True)))

    theta = [s for j in range(parameters) for s in (("theta_sigma", f"data[{j}]", f"θσ[{j + 1}]"),
                                                    (THETA_STAR_TOPIC, f"data[{j}]", f"θ*[{j + 1}]"))]
    columns = [
        [plot("y and y_m", [("y", "data", "y"), ("y_ref", "data", "y_m")]), plot("u", [("u", "data", "u")])],
        [plot("θσ and θ*", theta),
         plot("β", [("beta", f"data[{i}]", f"β{i + 1}") for i in range(candidates)])],
        [plot("σ", [("diagnostics", "data[1]", "σ")]),
         plot("J_i", [("diagnostics", f"data[{2 + i}]", f"J{i + 1}") for i in range(estimators)])],
    ]
    content = fl.SplitContainer(direction="row", items=[
        fl.SplitItem(content=fl.SplitContainer(direction="column", items=column)) for column in columns])
    return fl.Layout(content=content).to_json()


class LiveViewError(RuntimeError):
    """The live view could not be started (bad address, port in use)."""


def parse_address(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` as (host, port); HOST defaults to 127.0.0.1. ValueError naming the problem."""
    host, _, port = text.rpartition(":")
    host = host.strip("[]") or DEFAULT_HOST
    if not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"{text!r}: expected [HOST:]PORT with PORT in 0..65535 (0: any free port)")
    return host, int(port)


class LiveView:
    """A Foxglove WebSocket server carrying the graph's topics.

    Parameters
    ----------
    host : str
    port : int
        0: any free port (``port`` tells which).
    namespace : str
        The graph's namespace (channels carry the absolute topic names, as the bag does).
    sample_time : float
        Ts (s): a sample of step k is logged at k·Ts.

    Raises
    ------
    LiveViewError
        The server cannot listen on ``host:port``.
    """

    def __init__(self, host: str, port: int, namespace: str, sample_time: float):
        import foxglove
        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(name="multiamc", host=host, port=port, context=self._context)
        except RuntimeError as exc:
            reason = str(exc).removeprefix("FoxgloveError: ")
            raise LiveViewError(f"cannot serve the live view on {host}:{port}: {reason}") from None
        self.host = host
        self._ts_ns = sample_time_ns(sample_time)
        self._channels = {}
        for name, type_name in TOPIC_TYPES.items():
            msgdef, _ = TYPESTORE.generate_msgdef(type_name, ros_version=2)
            schema = foxglove.Schema(name=type_name, encoding="ros2msg", data=msgdef.encode())
            self._channels[name] = foxglove.Channel(full_topic(namespace, name), schema=schema,
                                                    message_encoding="cdr", context=self._context)

    @property
    def port(self) -> int:
        return self._server.port

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def log(self, topic: str, k: int, data: bytes) -> None:
        """Send one sample (its CDR bytes) of step ``k`` to every subscribed viewer; never blocks."""
        self._channels[topic].log(bytes(data), log_time=k * self._ts_ns)

    def close(self) -> None:
        """Stop the server (viewers are disconnected)."""
        self._server.stop()
