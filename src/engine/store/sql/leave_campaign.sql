DELETE FROM campaign_jobs WHERE campaign_id = {campaign} AND job_key IN ({keys})
