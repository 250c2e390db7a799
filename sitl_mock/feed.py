"""``python -m sitl_mock.feed TRAFFIC.toml --port P [...]``: a ground ADS-B feed on its own
(:class:`sitl_mock.traffic_feed.TrafficSender`, with or without HEARTBEAT), for flights against
real autopilots.  ``--help`` lists the options."""

from sitl_mock.traffic_feed import main

if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
