"""``python -m forcelfd``: the Hydra app (``+experiment=NAME`` chooses what to run)."""

from forcelfd.app import main

if __name__ == "__main__":
    main()
