"""`obm bag play` (obm_control.cli.bag:play over obm_msgs_py.bag.player): same arguments."""
import sys
from obm_control.cli.main import main
sys.exit(main(["bag", "play", *sys.argv[1:]]))
