"""``python -m ltl_torchrl.collectors --rank R --num-workers W --master-addr A --master-port P``:
one collection node of a ``collector.launcher=submitit_delayed`` run (``docs/scaling.md``)."""

from ltl_torchrl.collectors.factory import worker_main

if __name__ == "__main__":
    worker_main()
