"""rosbag2 (MCAP, Jazzy) recording of multiamc runs: write, read back, check, recover, plot."""
from .reader import RecordedRun, check_complete, read_bag, run_metrics
from .recover import recover
from .shutdown import install_close_on_signal
from .storage import BagError
from .writer import BagRecorder

__all__ = ["BagError", "BagRecorder", "RecordedRun", "check_complete", "install_close_on_signal", "read_bag",
           "recover", "run_metrics"]
